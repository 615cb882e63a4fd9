"""The results store of a study: Parquet files in `<results>/runs/` (one row per finished run:
every config field, run_id, status, timings, final and best evaluation, provenance) and
`<results>/curves/` (one row per logged step). Each run is committed atomically: its curves
first, then its runs row, each written to a hidden temporary name and renamed, so a reader
(`pandas.read_parquet(DIR + "/runs")`, which skips names starting with '.') never sees half a run
and a run counts as done only once its runs row exists. Appending never rewrites earlier runs.
"""

from __future__ import annotations

import json
import socket
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.dataset as ds

from recipe.io import rows_table, write_parquet_atomic
from recipe.train import RunResult


def _best(rows: list[dict[str, Any]], key: str) -> float:
    values = [r[key] for r in rows if r.get(key) is not None]
    return max(values) if values else float("nan")


def _number(value: Any) -> float:
    """NaN, not null, for a missing number: every file then has the same column types."""
    return float("nan") if value is None else float(value)


def run_row(result: RunResult, seconds: float, error: str = "") -> dict[str, Any]:
    summary = result.summary()
    return {
        **result.config.model_dump(),
        "run_id": result.run_id,
        "status": result.status,
        "steps": summary["steps"],
        "seconds": seconds,
        "updates_per_second": summary["updates_per_second"],
        "eval_return_mean": _number(summary.get("eval_return_mean")),
        "best_eval_return_mean": _best(result.rows, "eval_return_mean"),
        "eval_normalized_mean": _number(summary.get("eval_normalized_mean")),
        "best_eval_normalized_mean": _best(result.rows, "eval_normalized_mean"),
        "error": error or result.error,
        "host": socket.gethostname(),
        **result.provenance,
    }


class ResultsStore:
    def __init__(self, root: str | Path):
        self.root = Path(root)
        self.runs_dir, self.curves_dir = self.root / "runs", self.root / "curves"
        self.running_dir = self.root / ".running"  # hidden: readers of the store never see it

    def write(self, result: RunResult, seconds: float, error: str = "") -> None:
        rows = [{"run_id": result.run_id, **r} for r in result.rows]
        if rows:
            write_parquet_atomic(rows_table(rows), self.curves_dir / f"{result.run_id}.parquet")
        row = run_row(result, seconds, error)
        table = pa.Table.from_pylist([row]).replace_schema_metadata({b"recipe.config": json.dumps(result.config.model_dump()).encode()})
        write_parquet_atomic(table, self.runs_dir / f"{result.run_id}.parquet")  # the commit: the run is done from here

    def statuses(self) -> dict[str, dict[str, str]]:
        """run_id -> {status, code_version} of every committed run."""
        if not self.runs_dir.is_dir() or not any(self.runs_dir.glob("*.parquet")):
            return {}
        table = ds.dataset(self.runs_dir, format="parquet", exclude_invalid_files=False).to_table(
            columns=["run_id", "status", "code_version"]
        )
        return {r["run_id"]: {"status": r["status"], "code_version": r["code_version"]} for r in table.to_pylist()}
