"""Synthetic results stores with known answers, for the analysis tests and the load benchmark.

`write_synthetic_store(root, configs, score)` writes one runs row per RunConfig (the columns of
jobs/store.run_row, so run_ids match the real spec's runs) and a few curve rows per run, each
compacted into one `part-synthetic.parquet` in runs/ and curves/. `score(cfg)` is the run's best
normalized return; its final one is a little lower, its returns follow from the task's reference.
"""

from __future__ import annotations

import socket
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from recipe.config import RunConfig
from recipe.envs.two_step import Q_TOT_COLUMNS
from recipe.provenance import provenance
from recipe.references import REFERENCES

FINAL_DROP = 0.05  # final evaluation = best - FINAL_DROP: "best" and "final" rules disagree by a known amount


def _to_return(task: str, normalized):
    ref = REFERENCES.get(task)
    return normalized if ref is None else ref.min + normalized * (ref.max - ref.min)


def _run_row(cfg: RunConfig, best: float, status: str, q_tot: np.ndarray | None, prov: dict) -> dict:
    final = best - FINAL_DROP
    has_reference = cfg.task in REFERENCES
    row = {
        **cfg.model_dump(),
        "run_id": cfg.run_id(),
        "status": status,
        "steps": cfg.num_updates,
        "seconds": 1.0,
        "eval_seconds": 0.1,
        "updates_per_second": 100.0,
        "eval_return_mean": _to_return(cfg.task, final),
        "best_eval_return_mean": _to_return(cfg.task, best),
        "eval_normalized_mean": final if has_reference else float("nan"),
        "best_eval_normalized_mean": best if has_reference else float("nan"),
        "error": "Traceback (most recent call last):\nRuntimeError: synthetic failure" if status == "failed" else "",
        "host": socket.gethostname(),
        **prov,
    }
    if q_tot is not None:
        row.update(dict(zip(Q_TOT_COLUMNS, map(float, q_tot.reshape(-1)), strict=True)))
    return row


def _curve(cfg: RunConfig, best: float, rows: int) -> dict[str, np.ndarray]:
    """`rows` logged steps, each with an evaluation; the return climbs to `best`, then ends FINAL_DROP lower.
    Mix without normalization grows its Q_tot, TD loss, actor loss and gradient norm (the paper's divergence)."""
    total = cfg.num_updates + (cfg.online_updates if cfg.mode == "offline_to_online" else 0)
    steps = np.linspace(total / rows, total, rows)
    if cfg.mode == "offline_to_online":  # like the trainer's, the last offline step is logged
        half = rows // 2
        offline = np.linspace(cfg.num_updates / half, cfg.num_updates, half)
        steps = np.concatenate(
            [offline, cfg.num_updates + np.linspace(cfg.online_updates / (rows - half), cfg.online_updates, rows - half)]
        )
    steps = steps.round().astype(np.int64)
    frac = steps / total
    normalized = best * np.minimum(frac / 0.8, 1.0)
    normalized[-1] = best - FINAL_DROP
    growth = np.exp(8 * frac) if (cfg.decomposition, cfg.normalization) == ("mix", "none") else 1 + frac
    offline = steps <= cfg.num_updates if cfg.mode == "offline_to_online" else np.full(rows, cfg.mode != "online")
    out = {
        "run_id": np.full(rows, cfg.run_id(), dtype=object),
        "step": steps,
        "phase": np.where(offline, "offline", "online"),
        "loss": 1.0 * growth,
        "grad_norm": 10.0 * growth,
        "td_loss_raw": 0.5 * growth,
        "td_loss_norm": 0.5 * np.ones(rows),
        "svn_scale": np.ones(rows),
        "q_tot_mean": 50.0 * growth,
        "q_tot_abs_max": 80.0 * growth,
        "actor_loss": -50.0 * growth,
        "updates_per_second": np.full(rows, 100.0),
        "eval_return_mean": _to_return(cfg.task, normalized),
        "eval_return_std": np.full(rows, 1.0),
        "eval_return_min": _to_return(cfg.task, normalized - 0.02),
        "eval_return_max": _to_return(cfg.task, normalized + 0.02),
        "eval_normalized_mean": normalized if cfg.task in REFERENCES else np.full(rows, np.nan),
    }
    if cfg.extraction == "awr":
        out.update(awr_weight_mean=np.ones(rows), awr_weight_max=np.full(rows, 5.0), awr_weight_clipped=np.zeros(rows))
    return out


def _concat(curves: list[dict[str, np.ndarray]]) -> pa.Table:
    """One table of every run's rows; NaN where a run lacks a column (awr_* of a BRAC run)."""
    columns = list(dict.fromkeys(k for c in curves for k in c))
    nan = {len(c["step"]): np.full(len(c["step"]), np.nan) for c in curves}
    return pa.table({k: np.concatenate([c.get(k, nan[len(c["step"])]) for c in curves]) for k in columns})


def write_synthetic_store(
    root: str | Path,
    configs: Sequence[RunConfig],
    score: Callable[[RunConfig], float],
    status: Callable[[RunConfig], str] = lambda cfg: "ok",
    q_tot: Callable[[RunConfig], np.ndarray] | None = None,
    curve_rows: int = 11,
) -> Path:
    """Write the store; `q_tot(cfg)` gives the two-step game's [3, 2, 2] Q_tot (default: none)."""
    root = Path(root)
    prov = provenance("synthetic")
    runs, curves = [], []
    for cfg in configs:
        best, state = float(score(cfg)), status(cfg)
        matrices = q_tot(cfg) if q_tot is not None and cfg.task == "two_step_game" else None
        runs.append(_run_row(cfg, best, state, matrices, prov))
        if state != "failed" and curve_rows:
            curves.append(_curve(cfg, best, curve_rows))
    for folder in ("runs", "curves"):
        (root / folder).mkdir(parents=True, exist_ok=True)
    # Runs differ in columns (q_tot_* for the two-step game): a DataFrame of the dicts takes their union.
    pq.write_table(pa.Table.from_pandas(pd.DataFrame(runs), preserve_index=False), root / "runs" / "part-synthetic.parquet")
    if curves:
        pq.write_table(_concat(curves), root / "curves" / "part-synthetic.parquet")
    return root
