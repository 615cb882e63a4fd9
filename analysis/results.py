"""Read a results store (jobs/store.py) into two pandas DataFrames.

`runs`: one row per finished run (every RunConfig field as a column, status, timings, final and
best evaluation, provenance, the two-step game's Q_tot, and `dataset_content`: which data it trained
on, recipe.data.identity). `curves`: one row per logged step.

The store's files are `<run_id>.parquet` (one run) or `part-<id>.parquet` (many runs, after
compaction); names starting with '.' or '_' are being written or hidden and are skipped. Files
differ in columns (q_tot_* only for the two-step game, awr_* only for AWR runs), so the schema is
the union of all files'. The store reads them (ResultsStore.read_table: an interrupted compaction
repaired first, an unreadable file quarantined); a run found twice is kept once, its latest row (a
retried run), else its first. A partial study loads as what it has.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc

from jobs.store import ResultsStore, latest_rows


@dataclass
class Results:
    """A store's runs, and its curves read when first asked for: `curves` (every column of every
    committed run) or `curves_of(run_ids, columns)`, which reads only those rows and columns."""

    root: Path
    runs: pd.DataFrame
    loaded_curves: pd.DataFrame | None  # None: not read yet
    files: dict[str, int]  # visible files read from runs/ and curves/
    duplicates: int  # runs rows dropped because their run_id was already read
    seconds: float  # time taken by load()
    sources: list[Results] = field(default_factory=list)  # a merge of several stores: theirs (analysis.report)

    @property
    def ok(self) -> pd.DataFrame:
        return self.runs[self.runs["status"] == "ok"]

    @property
    def curves(self) -> pd.DataFrame:
        if self.loaded_curves is None:
            self.loaded_curves = self.curves_of()
        return self.loaded_curves

    def curves_of(self, run_ids=None, columns: list[str] | None = None) -> pd.DataFrame:
        """The curve rows of `run_ids` (default: every committed run) with `run_id`, `step` and
        `columns` (default: all; those no file has are left out), in store order, each step once."""
        if self.loaded_curves is not None:
            rows = self.loaded_curves if run_ids is None else self.loaded_curves[self.loaded_curves["run_id"].isin(run_ids)]
            return rows if columns is None else rows[[c for c in dict.fromkeys(["run_id", "step", *columns]) if c in rows]]
        if self.sources:
            return pd.concat([r.curves_of(run_ids, columns) for r in self.sources], ignore_index=True)
        return _curves_frame([self._curves_table(run_ids, columns)])

    def curve_rows(self) -> int:
        """How many curve rows `curves` holds, counted without reading them into pandas."""
        if self.loaded_curves is not None:
            return len(self.loaded_curves)
        if self.sources:
            return sum(r.curve_rows() for r in self.sources)
        table = self._curves_table(None, [])
        return 0 if table is None else table.num_rows

    def _curves_table(self, run_ids, columns: list[str] | None) -> pa.Table | None:
        """Curves of committed runs (of `run_ids`) as Arrow, each step of a run once. The store's
        index says which runs the curves files hold and which are there twice (in two files, or
        twice in one), so a plain read of a finished study neither filters nor de-duplicates."""
        store = ResultsStore(self.root)
        held = store.indexed("curves", ("run_id", "repeats"))
        if held is None:
            return None
        ids = self.runs["run_id"] if run_ids is None else self.runs["run_id"][self.runs["run_id"].isin(run_ids)]
        wanted = pa.array(ids.astype(str).tolist(), pa.string())
        # A curve of a run whose runs row is not yet committed is not a result yet: read only where some are
        unwanted = not pc.all(pc.is_in(held.column("run_id"), value_set=wanted)).as_py()
        per_run = held.group_by("run_id").aggregate([("run_id", "count"), ("repeats", "any")])
        twice = pc.filter(per_run.column("run_id"), pc.or_(pc.greater(per_run.column("run_id_count"), 1), per_run.column("repeats_any")))
        read = None if columns is None else list(dict.fromkeys(["run_id", "step", *columns]))
        table, _ = store.read_table("curves", read, where=pc.field("run_id").isin(wanted) if unwanted else None)
        if table is None or not len(twice):
            return table
        # A run's rows repeat where its curves are in two files (a retry's fresh file beside the part it
        # was in, an interrupted compaction): only those runs' rows are looked at, the first of each step kept.
        rows = np.flatnonzero(pc.is_in(table.column("run_id"), value_set=twice.combine_chunks()).to_numpy(zero_copy_only=False))
        steps = table.select(["run_id", "step"]).take(pa.array(rows)).to_pandas()
        keep = np.ones(table.num_rows, bool)
        keep[rows[steps.duplicated(["run_id", "step"], keep="first").to_numpy()]] = False
        return table if keep.all() else table.filter(pa.array(keep))


def _curves_frame(box: list[pa.Table | None]) -> pd.DataFrame:
    """The table in `box` (its only reference, taken out) as pandas, one column at a time, each freed
    once converted, so the peak is about the larger of the two, not both (a large study's curves are
    gigabytes)."""
    table = box.pop()
    if table is None:
        return pd.DataFrame({"run_id": pd.Series(dtype="str"), "step": pd.Series(dtype="int64")})
    columns = {}
    for name in table.column_names:
        columns[name] = table.column(0).to_pandas()
        table = table.remove_column(0)
        pa.default_memory_pool().release_unused()
    return pd.DataFrame(columns, copy=False)


def with_config_defaults(runs: pd.DataFrame) -> pd.DataFrame:
    """Config fields that rows written before the field existed lack (NaN) get the field's default:
    those runs ran with what is now the default (a new field enters run_id only away from it), so
    old and new rows of one design must not read as two settings."""
    from recipe.config import RunConfig, stored_as

    if "source_format" in runs and len(runs) and runs["source_format"].notna().all():
        return runs  # runs imported from another tool's file (analysis.marl_eval): none ran with our config
    filled = {}
    for name in RunConfig.model_fields:
        before = stored_as(name)  # the default, or what the code did before an author's setting became it
        if name not in runs and len(runs):  # a field added since (an option's new param): every row ran at it
            filled[name] = pd.Series([before] * len(runs), index=runs.index, dtype=object).infer_objects()
        elif name in runs and before is not None and runs[name].isna().any():
            filled[name] = runs[name].astype(object).where(runs[name].notna(), before).infer_objects()
    # the columns filled are new; the rest are shared, not copied (a million runs' frame is a gigabyte)
    return pd.DataFrame({**{c: runs[c] for c in runs}, **filled}, copy=False) if filled else runs


def with_dataset_content(runs: pd.DataFrame) -> pd.DataFrame:
    """`dataset_content`: one label per content each run trained on (recipe.data.identity.content_key:
    `v2` for a built tier's version, else its checksum's first digits; "" for an online run)."""
    from recipe.data.identity import content_key

    if "dataset_checksum" not in runs or runs.empty:
        return runs.assign(dataset_content="")
    versions = runs["dataset_version"] if "dataset_version" in runs else pd.Series("", index=runs.index)
    columns = [runs["task"], versions, runs["dataset_checksum"]]
    # a study trains on a few datasets: each column's codes, then one code per (task, version, checksum)
    key, names = np.zeros(len(runs), np.int64), []
    for column in columns:
        codes, uniques = pd.factorize(column)  # -1 where missing: read as ""
        names.append([*map(str, uniques), ""])
        key = key * len(names[-1]) + np.where(codes < 0, len(uniques), codes)
    inverse, distinct = pd.factorize(key)
    labels = []
    for k in distinct:
        parts = []
        for values in reversed(names):
            k, code = divmod(int(k), len(values))
            parts.append(values[code])
        task, version, checksum = reversed(parts)
        labels.append("" if checksum in ("", "online") else content_key(task, version, checksum))
    content = np.array(labels, dtype=object)[inverse]
    return pd.DataFrame({**{c: runs[c] for c in runs}, "dataset_content": content}, index=runs.index, copy=False)


def split_by_content(runs: pd.DataFrame) -> tuple[pd.DataFrame, list[str]]:
    """A dataset name whose runs trained on different data reads as one dataset per content
    (`medium [v1]`, `medium [v2]`), so no figure or table averages them; and one line per name split."""
    if "dataset_content" not in runs or runs.empty:
        return runs, []
    offline = runs["dataset_content"] != ""
    contents = runs[offline].groupby(["task", "dataset"])["dataset_content"].unique()
    mixed = contents[contents.map(len) > 1]
    if mixed.empty:
        return runs, []
    runs = runs.copy()
    notes = []
    for (task, dataset), labels in mixed.items():
        rows = offline & (runs["task"] == task) & (runs["dataset"] == dataset)
        runs.loc[rows, "dataset"] = runs.loc[rows, "dataset"] + " [" + runs.loc[rows, "dataset_content"] + "]"
        counts = runs[rows].groupby("dataset_content").size()
        shown = ", ".join(f"{k}: {n} runs" for k, n in counts.items())
        notes.append(f"{task}/{dataset}: runs trained on {len(labels)} different datasets ({shown}), drawn apart")
    return runs, notes


def _empty_runs() -> pd.DataFrame:
    return pd.DataFrame({"run_id": pd.Series(dtype="str"), "status": pd.Series(dtype="str")})


def runs_frame(runs_table) -> pd.DataFrame:
    """The runs rows of a store's runs table (ResultsStore.read_table): one row per run (its latest),
    config defaults filled, `dataset_content` added; an empty frame for a store without runs."""
    if runs_table is None:
        return _empty_runs()
    return with_dataset_content(with_config_defaults(_objects_frame([latest_rows(runs_table)])))


def _objects_frame(box: list[pa.Table]) -> pd.DataFrame:
    """The table in `box` (its only reference, taken out) as pandas, one column at a time, each freed
    once converted. A dictionary-encoded string column (ResultsStore.read_table's `dictionaries`)
    becomes the object column plain strings give (None where missing), its few distinct strings
    shared by every row: 8 bytes a row, not a string each."""
    table = box.pop()
    columns = {}
    for name in table.column_names:
        column = table.column(0)
        if pa.types.is_dictionary(column.type) and column.num_chunks:
            column = column.unify_dictionaries()  # one dictionary for every file's chunk
            values = np.append(np.asarray(column.chunk(0).dictionary.to_pylist(), dtype=object), None)
            codes = np.concatenate([chunk.indices.fill_null(-1).to_numpy() for chunk in column.chunks])
            columns[name] = pd.Series(values[codes], dtype=object, copy=False)
        else:
            columns[name] = column.to_pandas(deduplicate_objects=False)  # run_id: each row its own (hashing them took 20x longer)
        table = table.remove_column(0)
    pa.default_memory_pool().release_unused()
    return pd.DataFrame(columns, copy=False)


def load(path: str | Path) -> Results:
    """The store at `path`: its runs now, its curves when first asked for (Results.curves, curves_of)."""
    start = time.perf_counter()
    root = Path(path)
    if not root.is_dir():
        raise FileNotFoundError(f"no results store at {root}")
    store = ResultsStore(root)
    runs_table, runs_files = store.read_table("runs", dictionaries=True)
    before = runs_table.num_rows if runs_table is not None else 0
    runs = runs_frame(runs_table)
    files = {"runs": runs_files, "curves": len(store.files(store.curves_dir) + store.moved_aside("curves"))}
    return Results(root, runs, None, files, before - len(runs), time.perf_counter() - start)
