"""A finished run's rows, as the store commits them: its runs row (every config field, run_id,
status, timings, final and best evaluation, provenance, the task's own columns) and its curves rows;
made where the run trained (a Ray worker, or the serial driver) and committed by the driver."""

from __future__ import annotations

import socket
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from recipe.config import RunConfig

if TYPE_CHECKING:  # torch: a plan reads this module, only a trained run has a result
    from recipe.run import RunResult


@dataclass
class Finished:
    """One run's rows, made where it trained (a Ray worker, or the serial driver) and committed by the driver."""

    run_id: str
    row: dict[str, Any]
    curves: list[dict[str, Any]]

    @property
    def status(self) -> str:
        return self.row["status"]


def _best(rows: list[dict[str, Any]], key: str) -> float:
    values = [r[key] for r in rows if r.get(key) is not None]
    return max(values) if values else float("nan")


def _number(value: Any) -> float:
    """NaN, not null, for a missing number: every file then has the same column types."""
    return float("nan") if value is None else float(value)


def _task_columns(result: RunResult) -> dict[str, float]:
    """What the run's task adds to its row (the two-step game: its learned Q_tot)."""
    from recipe.tasks import task_extras

    return task_extras(result)[0]


def run_row(result: RunResult, seconds: float, error: str = "") -> dict[str, Any]:
    summary = result.summary()
    return {
        **result.config.model_dump(),
        "run_id": result.run_id,
        "status": result.status,
        "steps": summary["steps"],
        "seconds": seconds,  # a packed run's share: its pack's wall time over pack_size
        "pack_size": summary["pack_size"],
        "resumed_from": summary["resumed_from"],  # where its last attempt picked up its checkpoint (0: from the start)
        "eval_seconds": _number(summary.get("eval_seconds")),
        "updates_per_second": summary["updates_per_second"],
        "eval_return_mean": _number(summary.get("eval_return_mean")),
        "best_eval_return_mean": _best(result.rows, "eval_return_mean"),
        "eval_normalized_mean": _number(summary.get("eval_normalized_mean")),
        "best_eval_normalized_mean": _best(result.rows, "eval_normalized_mean"),
        "error": error or result.error,
        "host": socket.gethostname(),
        "finished_at": time.time(),  # a retried run reads as its latest row
        **result.provenance,
        **_task_columns(result),
    }


def _stopped(cfg: RunConfig, status: str, error: str) -> Finished:
    row = {**cfg.model_dump(), "run_id": cfg.run_id(), "status": status, "error": error, "host": socket.gethostname()}
    return Finished(cfg.run_id(), {**row, "finished_at": time.time()}, [])


def timed_out(cfg: RunConfig, timeout_s: float) -> Finished:
    """A run stopped because it passed the spec's `resources.timeout_s` (hung in env.step, say)."""
    return _stopped(cfg, "failed", f"timeout: stopped after resources.timeout_s = {timeout_s:g} s")


def lost(cfg: RunConfig, reason: str) -> Finished:
    """A run whose worker died every time Ray tried it: recorded, with why, so that a resume does not
    try it blindly again (`recipe sweep run --retry-failed` does)."""
    return _stopped(cfg, "lost", reason)


def finished(result: RunResult, seconds: float, error: str = "") -> Finished:
    return Finished(result.run_id, run_row(result, seconds, error), [{"run_id": result.run_id, **r} for r in result.rows])
