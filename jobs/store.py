"""The results store of a study: Parquet in `<results>/runs/` (one row per finished run: every
config field, run_id, status, timings, final and best evaluation, provenance) and
`<results>/curves/` (one row per logged step). `pandas.read_parquet(DIR + "/runs")` reads it.

Only the sweep driver writes (Ray workers return their rows to it), so the store needs no shared
filesystem and no cross-process locking beyond the compaction lock. A run is committed as one
file per table, each written to a hidden temporary name and renamed (readers skip names starting
with '.'): curves first, then the runs row, so a run counts as done only once its runs row exists.

Compaction keeps readers fast: 16,384 one-row files take pandas ~19 s, one file 0.04 s. It merges
the fresh `<run_id>.parquet` files into one `part-<batch>.parquet`: write the part hidden, move the
fresh files into `.compacting/<batch>/`, rename the part into place, delete the batch folder. A
crash at any step is repaired by `recover()` (the batch folder is put back unless its part exists),
so no run is lost or doubled; a reader in the millisecond between the move and the rename sees
the batch's runs missing, never twice. Committed rows are never rewritten except by `compact(merge_parts=True)`.
"""

from __future__ import annotations

import fcntl
import json
import os
import shutil
import socket
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.dataset as ds
import pyarrow.parquet as pq

from recipe.config import RunConfig
from recipe.io import rows_table, write_parquet_atomic
from recipe.train import RunResult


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
    from recipe.tasks import get_task

    task = get_task(result.config.task)
    return task.run_extras(result)[0] if task.run_extras else {}


def run_row(result: RunResult, seconds: float, error: str = "") -> dict[str, Any]:
    summary = result.summary()
    return {
        **result.config.model_dump(),
        "run_id": result.run_id,
        "status": result.status,
        "steps": summary["steps"],
        "seconds": seconds,
        "eval_seconds": _number(summary.get("eval_seconds")),
        "updates_per_second": summary["updates_per_second"],
        "eval_return_mean": _number(summary.get("eval_return_mean")),
        "best_eval_return_mean": _best(result.rows, "eval_return_mean"),
        "eval_normalized_mean": _number(summary.get("eval_normalized_mean")),
        "best_eval_normalized_mean": _best(result.rows, "eval_normalized_mean"),
        "error": error or result.error,
        "host": socket.gethostname(),
        **result.provenance,
        **_task_columns(result),
    }


def finished(result: RunResult, seconds: float, error: str = "") -> Finished:
    return Finished(result.run_id, run_row(result, seconds, error), [{"run_id": result.run_id, **r} for r in result.rows])


class ResultsStore:
    def __init__(self, root: str | Path):
        self.root = Path(root)
        self.runs_dir, self.curves_dir = self.root / "runs", self.root / "curves"
        self.running_dir = self.root / ".running"  # hidden: readers of the store never see it
        self._compacting = self.root / ".compacting"

    # --- writing
    def commit(self, run: Finished) -> None:
        if run.curves:
            write_parquet_atomic(rows_table(run.curves), self.curves_dir / f"{run.run_id}.parquet")
        config = {k: run.row[k] for k in RunConfig.model_fields}
        table = pa.Table.from_pylist([run.row]).replace_schema_metadata({b"recipe.config": json.dumps(config).encode()})
        write_parquet_atomic(table, self.runs_dir / f"{run.run_id}.parquet")  # the commit: the run is done from here

    # --- reading
    def files(self, folder: Path) -> list[Path]:
        return sorted(p for p in folder.glob("*.parquet") if not p.name.startswith((".", "_"))) if folder.is_dir() else []

    def read_runs(self, columns: list[str] | None = None) -> pa.Table:
        """Every committed run once (the first row of a run_id wins: a fresh file left over from an
        interrupted compaction repeats a row already in a part)."""
        for attempt in range(5):
            files = self.files(self.runs_dir)
            if not files:
                return pa.table({"run_id": pa.array([], pa.string())})
            try:
                table = ds.dataset(files, format="parquet").to_table(columns=columns)
                break
            except FileNotFoundError:  # a compaction moved a file between the listing and the read: list again
                if attempt == 4:
                    raise
        ids = table.column("run_id").to_pylist()
        if len(set(ids)) == len(ids):
            return table
        first = {rid: i for i, rid in reversed(list(enumerate(ids)))}
        return table.take(sorted(first.values()))

    def statuses(self, extra: tuple[str, ...] = ()) -> dict[str, dict[str, Any]]:
        """run_id -> {status, code_version, *extra} of every committed run."""
        table = self.read_runs(["run_id", "status", "code_version", *extra])
        return {r.pop("run_id"): r for r in table.to_pylist()}

    # --- compaction
    @contextmanager
    def _lock(self) -> Iterator[None]:
        self.root.mkdir(parents=True, exist_ok=True)
        with open(self.root / ".lock", "w") as handle:
            fcntl.flock(handle, fcntl.LOCK_EX)  # one compactor at a time (a second driver, `sweep compact`)
            try:
                yield
            finally:
                fcntl.flock(handle, fcntl.LOCK_UN)

    def recover(self) -> None:
        """Finish or undo an interrupted compaction."""
        with self._lock():
            self._recover()

    def _recover(self) -> None:
        if not self._compacting.is_dir():
            return
        for batch in sorted(self._compacting.iterdir()):
            for moved in sorted(batch.iterdir()):
                folder = self.root / moved.name
                if not (folder / f"part-{batch.name}.parquet").exists():  # never committed: put the files back
                    for f in moved.iterdir():
                        if not (folder / f.name).exists():
                            os.replace(f, folder / f.name)
                    (folder / f".part-{batch.name}.tmp").unlink(missing_ok=True)
        shutil.rmtree(self._compacting)

    def compact(self, min_files: int = 2, merge_parts: bool = False) -> dict[str, int]:
        """Merge fresh files (and with `merge_parts`, the parts too) into one part per table;
        returns the number of files merged per table."""
        with self._lock():
            self._recover()
            runs_in_parts = set() if merge_parts else self._ids(self.files(self.runs_dir), parts=True)
            folders = (self.runs_dir, self.curves_dir)
            return {folder.name: self._compact(folder, min_files, merge_parts, runs_in_parts) for folder in folders}

    def _ids(self, files: list[Path], parts: bool) -> set[str]:
        chosen = [f for f in files if f.name.startswith("part-") == parts]
        return set(ds.dataset(chosen, format="parquet").to_table(columns=["run_id"]).column("run_id").to_pylist()) if chosen else set()

    def _compact(self, folder: Path, min_files: int, merge_parts: bool, runs_in_parts: set[str]) -> int:
        sources = [f for f in self.files(folder) if merge_parts or not f.name.startswith("part-")]
        if len(sources) < min_files:
            return 0
        tables, seen = [], set(runs_in_parts)
        for f in sources:
            table = pq.read_table(f)
            ids = set(table.column("run_id").to_pylist())
            if ids <= seen:  # a leftover copy of a run already compacted
                continue
            seen |= ids
            tables.append(table)
        if not tables:  # every source repeats a compacted run
            for f in sources:
                f.unlink()
            return len(sources)
        batch = uuid.uuid4().hex[:12]
        hidden = folder / f".part-{batch}.tmp"
        pq.write_table(pa.concat_tables(tables, promote_options="permissive"), hidden)
        moved = self._compacting / batch / folder.name
        moved.mkdir(parents=True)
        for f in sources:
            os.replace(f, moved / f.name)
        os.replace(hidden, folder / f"part-{batch}.parquet")  # the commit of the compaction
        shutil.rmtree(self._compacting)  # only this compactor (it holds the lock) has anything there
        return len(sources)
