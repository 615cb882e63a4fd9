"""Live tracking of a run's curves, off by default (`tracking=tensorboard`). TensorBoard because its
writer ships with PyTorch (`torch.utils.tensorboard`), its package installs cleanly here (pure Python
plus a prebuilt data server) and its event files are plain local files a cluster's shared disk
holds; MLflow's file store works too but brings a server stack we do not otherwise need.

Each logged row (diagnostics every log_every, evaluations every eval_every) becomes scalars at its
update step: `train/<metric>` and `eval/<metric>`. Runs log under
<tracking_dir>/<task>/<dataset>/<decomposition>+<value_learning>+<extraction>+<normalization>/seed<seed>-<run_id>,
so TensorBoard's run selector groups a sweep's runs by design cell (filter with a regex on the path).
A packed run's members each log to their own run there, exactly as each would alone (recipe.packed);
a search's trials each log under <tracking_dir>/<study>/trial<number> (jobs.search).
"""

from __future__ import annotations

import math
from pathlib import Path

from recipe.config import RunConfig

EVAL_PREFIX = "eval_"
SKIP = {"step", "phase"}


def run_logdir(cfg: RunConfig) -> Path:
    root = Path(cfg.tracking_dir or "tensorboard")
    dataset = (cfg.dataset or "default").replace("/", "_") if cfg.mode != "online" else "online"
    cell = "+".join((cfg.decomposition, cfg.value_learning, cfg.extraction, cfg.normalization))
    return root / cfg.task.replace(":", "_") / dataset / cell / f"seed{cfg.seed}-{cfg.run_id()}"


class Tracker:
    def __init__(self, cfg: RunConfig):
        try:
            from torch.utils.tensorboard import SummaryWriter
        except ImportError as exc:  # tensorboard is an optional dependency
            raise ImportError("tracking=tensorboard needs the tensorboard package: pip install 'marl-recipe[track]'") from exc
        self.logdir = run_logdir(cfg)
        self.writer = SummaryWriter(str(self.logdir), flush_secs=10)  # flushed often: the point is to watch it live
        self.writer.add_text("config", "\n".join(f"    {k}: {v}" for k, v in sorted(cfg.active().items())), 0)

    def log(self, row: dict) -> None:
        step = int(row["step"])
        for key, value in row.items():
            if key in SKIP or not isinstance(value, int | float) or isinstance(value, bool) or not math.isfinite(value):
                continue
            tag = f"eval/{key.removeprefix(EVAL_PREFIX)}" if key.startswith(EVAL_PREFIX) else f"train/{key}"
            self.writer.add_scalar(tag, value, step)

    def close(self) -> None:
        self.writer.close()


def open_tracker(cfg: RunConfig) -> Tracker | None:
    return Tracker(cfg) if cfg.tracking == "tensorboard" else None


def tracked(cfg: RunConfig, folder: str | Path, track: bool = False) -> RunConfig:
    """`cfg` logging under `folder` when tracking is asked, by `track` (a sweep's --track) or by the
    config's own `tracking`; else `cfg` as it is. Execution fields only: the run id stays."""
    if not track and cfg.tracking == "none":
        return cfg
    return cfg.model_copy(update={"tracking": "tensorboard" if track else cfg.tracking, "tracking_dir": str(folder)})
