"""What a run is, whoever trains it (a run alone, recipe.train; a pack, recipe.packed; a worker,
jobs): its result (RunResult: rows, status, provenance, its agent), the task and dataset it opens,
what scores it and what produced it."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pyarrow as pa

from recipe.agent import Agent
from recipe.config import RunConfig, phases
from recipe.data.offline import OfflineData
from recipe.io import rows_table, write_parquet_atomic
from recipe.provenance import provenance
from recipe.tasks import Task, get_task

TIMING_KEYS = ("updates_per_second", "eval_seconds")  # row entries measured, not computed: they differ between repeats


@dataclass
class RunResult:
    config: RunConfig
    status: str  # ok | diverged | failed | interrupted (stopped at a checkpoint, resumable)
    rows: list[dict[str, Any]]
    provenance: dict[str, str]
    error: str = ""
    agent: Agent | None = field(default=None, repr=False)
    wall_seconds: float = float("nan")  # of this train() call (of the whole pack for packed runs)
    pack_size: int = 1  # runs trained together in one packed task (recipe.packed)
    resumed_from: int = 0  # the update its checkpoint held when this call started (0: from the start)

    @property
    def run_id(self) -> str:
        return self.config.run_id()

    def to_parquet(self, path: str | Path) -> Path:
        """One row per logged step, with run_id and status columns; the config and provenance are
        in the file's metadata."""
        rows = [{"run_id": self.run_id, "status": self.status, **row} for row in self.rows]
        table = rows_table(rows) if rows else pa.table({"run_id": pa.array([], pa.string())})
        meta = {
            b"recipe.config": json.dumps(self.config.model_dump()).encode(),
            b"recipe.provenance": json.dumps(self.provenance).encode(),
            b"recipe.status": self.status.encode(),
        }
        return write_parquet_atomic(table.replace_schema_metadata({**(table.schema.metadata or {}), **meta}), path)

    def summary(self) -> dict[str, Any]:
        """The run in one flat dict: identity, status, final diagnostics and final evaluation."""
        last = self.rows[-1] if self.rows else {}
        evals = [r for r in self.rows if "eval_return_mean" in r]
        speeds = [r["updates_per_second"] for r in self.rows if "updates_per_second" in r]
        out: dict[str, Any] = {
            "run_id": self.run_id,
            "status": self.status,
            "steps": int(last.get("step", 0)),
            "updates_per_second": float(sum(speeds) / len(speeds)) if speeds else float("nan"),
            "eval_return_mean": evals[-1]["eval_return_mean"] if evals else None,
        }
        if evals:
            out.update({k: v for k, v in evals[-1].items() if k.startswith("eval_")})
        # Where the time went: the whole call, and of it the evaluations (rows hold each one's seconds).
        out["eval_seconds"] = float(sum(r.get("eval_seconds", 0.0) for r in self.rows))
        out["wall_seconds"] = self.wall_seconds
        out["pack_size"] = self.pack_size
        out["resumed_from"] = self.resumed_from
        if self.error:
            out["error"] = self.error
        out.update({k: v for k, v in last.items() if k not in out})
        return out


def open_run(cfg: RunConfig, data: OfflineData | None = None) -> tuple[Task, OfflineData | None]:
    """The run's task in the layout its dataset was recorded in (or the one it names), and its
    dataset (read under that layout's rules; none for an online run), checked to match."""
    offline = phases(cfg)[0][0] == "offline"
    task = get_task(cfg.task).resolve(cfg.layout, cfg.dataset if offline else "", data)
    if data is None and offline:
        data = task.dataset(cfg.dataset, cfg.dataset_size)
    elif data is not None:
        task.check_sizes(data)
    return task, data


def score_key(task: Task, data: OfflineData | None) -> str | None:
    """Built tiers score against their own reference; other data against its layout's (None: unscored)."""
    return (data.metadata.get("reference_key") if data is not None else None) or task.current.reference


def run_provenance(task: Task, data: OfflineData | None) -> dict[str, str]:
    """Code, libraries and dataset checksum, plus the layout the run used and what scored it."""
    base = provenance(data.checksum if data is not None else "online")
    version = data.metadata.get("dataset_version", "") if data is not None else ""
    return {**base, "env_layout": task.current.name, "score_reference": score_key(task, data) or "", "dataset_version": str(version)}
