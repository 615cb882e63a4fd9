"""Live tracking of a run's curves, off by default: `tracking=tensorboard` or `tracking=wandb`. The
Parquet store stays the record; these are for watching runs as they train.

TensorBoard because its writer ships with PyTorch (`torch.utils.tensorboard`), its package installs
cleanly here and its event files are plain local files a cluster's shared disk holds. Each logged
row (diagnostics every log_every, evaluations every eval_every) becomes scalars at its update step:
`train/<metric>` and `eval/<metric>`. Runs log under
<tracking_dir>/<task>/<dataset>/<decomposition>+<value_learning>+<extraction>+<normalization>/seed<seed>-<run_id>,
so TensorBoard's run selector groups a sweep's runs by design cell (filter with a regex on the path).

Weights & Biases, where OG-MARL, Mava, BenchMARL and CleanRL log (the `wandb` extra): one W&B run
per run id (its name and id), in the project `tracking_project` (a sweep's study name), grouped by
design cell, with the run's active config, every logged row as history at its update step, and its
final metrics as summary. Offline unless W&B is configured (WANDB_MODE, WANDB_API_KEY or a netrc
entry for api.wandb.ai), so it works on a machine without network; `wandb sync <tracking_dir>/wandb/offline-run-*`
uploads later.

A packed run's members each log to their own run, exactly as each would alone (recipe.packed); a
search's trials each log under <tracking_dir>/<study>/trial<number> (jobs.search).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

from recipe.config import RunConfig

EVAL_PREFIX = "eval_"
SKIP = {"step", "phase"}
FOLDERS = {"tensorboard": "tensorboard", "wandb": "wandb"}  # a sweep's live logs: <results>/<folder>


def design_cell(cfg: RunConfig) -> tuple[str, str, str]:
    """(task, dataset, decomposition+value_learning+extraction+normalization): where a run's curves group."""
    dataset = (cfg.dataset or "default").replace("/", "_") if cfg.mode != "online" else "online"
    return cfg.task.replace(":", "_"), dataset, "+".join((cfg.decomposition, cfg.value_learning, cfg.extraction, cfg.normalization))


def run_logdir(cfg: RunConfig) -> Path:
    return Path(cfg.tracking_dir or "tensorboard").joinpath(*design_cell(cfg)) / f"seed{cfg.seed}-{cfg.run_id()}"


def scalars(row: dict) -> dict[str, float]:
    """A row's finite numbers, named as the trackers show them (train/<metric>, eval/<metric>)."""
    out = {}
    for key, value in row.items():
        if key in SKIP or not isinstance(value, int | float) or isinstance(value, bool) or not math.isfinite(value):
            continue
        out[f"eval/{key.removeprefix(EVAL_PREFIX)}" if key.startswith(EVAL_PREFIX) else f"train/{key}"] = float(value)
    return out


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
        for tag, value in scalars(row).items():
            self.writer.add_scalar(tag, value, step)

    def close(self) -> None:
        self.writer.close()


def wandb_mode() -> str:
    """W&B's own WANDB_MODE if set; online where the user configured W&B; offline otherwise."""
    if os.environ.get("WANDB_MODE"):
        return os.environ["WANDB_MODE"]
    netrc = Path(os.environ.get("NETRC", Path.home() / ".netrc"))
    configured = bool(os.environ.get("WANDB_API_KEY")) or (netrc.is_file() and "api.wandb.ai" in netrc.read_text(errors="ignore"))
    return "online" if configured else "offline"


class WandbTracker:
    def __init__(self, cfg: RunConfig):
        try:
            import wandb
        except ImportError as exc:  # an optional dependency
            raise ImportError("tracking=wandb needs the wandb package: pip install 'marl-recipe[wandb]'") from exc
        root = Path(cfg.tracking_dir or "wandb")
        root.mkdir(parents=True, exist_ok=True)
        self.run = wandb.init(
            project=cfg.tracking_project or "marl-recipe",
            group="/".join(design_cell(cfg)),
            name=cfg.run_id(),
            id=cfg.run_id(),
            config=cfg.active(),
            dir=str(root),
            mode=wandb_mode(),
            reinit="create_new",  # a pack's members are runs of their own, open side by side
            resume="allow",  # a run resumed from its checkpoint continues its W&B run (online)
            settings=wandb.Settings(silent=True, console="off"),
        )
        self.final: dict[str, float] = {}

    def log(self, row: dict) -> None:
        values = scalars(row)
        self.final.update(values)
        self.run.log(values, step=int(row["step"]))

    def close(self) -> None:
        self.run.summary.update(self.final)  # the run's final metrics: each one's last logged value
        self.run.finish()


def open_tracker(cfg: RunConfig) -> Tracker | WandbTracker | None:
    return {"tensorboard": Tracker, "wandb": WandbTracker}.get(cfg.tracking, lambda cfg: None)(cfg)


def tracked(cfg: RunConfig, folder: str | Path, track: str = "", project: str = "") -> RunConfig:
    """`cfg` logging under `folder` when tracking is asked, by `track` (a sweep's --track:
    tensorboard or wandb) or by the config's own `tracking`, into W&B project `project` unless the
    config names one; else `cfg` as it is. Execution fields only: the run id stays."""
    kind = track or cfg.tracking
    if kind == "none":
        return cfg
    return cfg.executing(tracking=kind, tracking_dir=str(folder), tracking_project=cfg.tracking_project or project)
