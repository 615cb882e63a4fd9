"""Read a results store (jobs/store.py) into two pandas DataFrames.

`runs`: one row per finished run (every RunConfig field as a column, status, timings, final and
best evaluation, provenance, the two-step game's Q_tot). `curves`: one row per logged step.

The store's files are `<run_id>.parquet` (one run) or `part-<id>.parquet` (many runs, after
compaction); names starting with '.' or '_' are being written or hidden and are skipped. Files
differ in columns (q_tot_* only for the two-step game, awr_* only for AWR runs), so the schema is
the union of all files'. A run found in two files (its own and a part, mid-compaction) is kept
once, from the first file in name order. A partial study loads as what it has.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.dataset as ds
import pyarrow.fs as pafs


def visible_parquet_files(folder: Path) -> list[str]:
    if not folder.is_dir():
        return []
    return sorted(str(p) for p in folder.glob("*.parquet") if not p.name.startswith((".", "_")))


def read_table(folder: Path, attempts: int = 3) -> tuple[pa.Table | None, int]:
    """Every visible file of `folder` as one table with the union of their columns (nulls where a
    file lacks one), and how many files; None when there is none. A file that compaction moves away
    between listing and reading (its rows are then in a new part) makes it list and read again."""
    while True:
        files = visible_parquet_files(folder)
        if not files:
            return None, 0
        try:
            factory = ds.FileSystemDatasetFactory(pafs.LocalFileSystem(), files, ds.ParquetFileFormat())
            schema = factory.inspect(promote_options="permissive")  # every file's schema, unified
            return factory.finish(schema).to_table(), len(files)  # rows in file order: "first" means first file
        except FileNotFoundError:
            attempts -= 1
            if attempts == 0:
                raise


@dataclass
class Results:
    root: Path
    runs: pd.DataFrame
    curves: pd.DataFrame
    files: dict[str, int]  # visible files read from runs/ and curves/
    duplicates: int  # runs rows dropped because their run_id was already read
    seconds: float  # time taken by load()

    @property
    def ok(self) -> pd.DataFrame:
        return self.runs[self.runs["status"] == "ok"]


def _empty_runs() -> pd.DataFrame:
    return pd.DataFrame({"run_id": pd.Series(dtype="str"), "status": pd.Series(dtype="str")})


def load(path: str | Path) -> Results:
    start = time.perf_counter()
    root = Path(path)
    if not root.is_dir():
        raise FileNotFoundError(f"no results store at {root}")
    (runs_table, runs_files), (curves_table, curves_files) = read_table(root / "runs"), read_table(root / "curves")
    runs = runs_table.to_pandas() if runs_table is not None else _empty_runs()
    before = len(runs)
    runs = runs.drop_duplicates("run_id", keep="first").reset_index(drop=True)
    if curves_table is not None:
        curves = curves_table.to_pandas()
        # Curves of a run whose runs row is not yet committed are not a result yet.
        curves = curves[curves["run_id"].isin(runs["run_id"])]
        curves = curves.drop_duplicates(["run_id", "step"], keep="first").reset_index(drop=True)
    else:
        curves = pd.DataFrame({"run_id": pd.Series(dtype="str"), "step": pd.Series(dtype="int64")})
    files = {"runs": runs_files, "curves": curves_files}
    return Results(root, runs, curves, files, before - len(runs), time.perf_counter() - start)
