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
so no run is lost or doubled. A read never writes: it waits for a compaction in progress (readers
share its lock) and reads an interrupted one as it stands, so no command sees a run missing or
twice, and a read-only copy of a store reads as the original. Each table is compacted
on its own: a stop between the runs part and the curves part leaves fresh curves files that the
next compaction merges (a fresh file is its run's latest commit, and replaces that run's rows in a part).
Committed rows are never rewritten except by `compact(merge_parts=True)`. A run stored twice
(retried after a failure) reads as its latest row (`finished_at`).

A file no reader can parse (a crash of the disk, a copy cut short) is skipped by reads with a
warning naming it, and moved into `<results>/quarantine/<table>/` by the next write (a run or a
compaction); its runs count as missing.
"""

from __future__ import annotations

import fcntl
import json
import os
import shutil
import uuid
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.dataset as ds
import pyarrow.fs as pafs
import pyarrow.parquet as pq

from jobs.index import INDEXED, FileIndex, check_results_file, file_stamp
from recipe.io import CHECKED_READS, FRESH, SHARED_MODE, rows_table, write_parquets_atomic

if TYPE_CHECKING:  # a status reads the store without the trainer's imports
    from jobs.rows import Finished


def latest_rows(table: pa.Table) -> pa.Table:
    """One row per run_id: the one with the latest `finished_at` (ties and rows without it: the first)."""
    ids = table.column("run_id").to_pylist()
    if len(set(ids)) == len(ids):
        return table
    times = table.column("finished_at").to_pylist() if "finished_at" in table.column_names else [None] * len(ids)
    best: dict[str, int] = {}
    for i, (run_id, t) in enumerate(zip(ids, times, strict=True)):
        j = best.get(run_id)
        if j is None or (t is not None and (times[j] is None or t > times[j])):
            best[run_id] = i
    return table.take(sorted(best.values()))


IMPORTED = "marl-eval"  # `source_format` of a run imported from a marl-eval file

FANOUT = 8  # parts of one tier merged into one (ResultsStore._merge_tiers)
MAX_MERGE_CELLS = 1 << 25  # parts larger together (rows x columns, about 8 bytes a cell held in memory) stay apart


def _tier(runs: int) -> int:
    """floor(log_FANOUT runs), in integers (a float log puts 4,096 below 8**4)."""
    tier = 0
    while runs >= FANOUT ** (tier + 1):
        tier += 1
    return tier


def _cells(f: Path) -> int:
    """A part's rows x columns (its footer says): what a merge holds in memory. Its size on disk, or
    even uncompressed, says little: a study's curves encode and compress many times over."""
    try:
        meta = pq.read_metadata(f)
    except (OSError, pa.ArrowInvalid):
        return 0  # unreadable: the merge's read quarantines it
    return meta.num_rows * meta.num_columns


class ResultsStore:
    def __init__(self, root: str | Path):
        self.root = Path(root)
        self.runs_dir, self.curves_dir = self.root / "runs", self.root / "curves"
        self.running_dir = self.root / ".running"  # hidden: readers of the store never see it
        self._compacting = self.root / ".compacting"
        self._written: dict[Path, tuple[tuple, pa.Table]] = {}  # what this store's commits wrote, for their compaction
        self.index = FileIndex(self.root)  # jobs/index.py

    # --- writing
    def commit(self, *runs: Finished) -> None:
        """Each run's curves file, then its row's file (the commit: the run is done from there). Runs
        committed together (a pack's) are written, then flushed, then renamed together: one wait for
        the disk, not one per file."""
        from recipe.config import RunConfig

        curves, rows = [], []
        for run in runs:
            config = {k: run.row[k] for k in RunConfig.model_fields}
            table = pa.Table.from_pylist([run.row]).replace_schema_metadata({b"recipe.config": json.dumps(config).encode()})
            curves += [(rows_table(run.curves), self.curves_dir / f"{run.run_id}.parquet")] if run.curves else []
            rows.append((table, self.runs_dir / f"{run.run_id}.parquet"))
        writes = curves + rows  # every curves file renamed before any row: a row's curves are there when it is
        for (table, path), written in zip(writes, write_parquets_atomic(writes, **FRESH), strict=True):
            self._written[path] = (file_stamp(written), table)  # kept until the compaction that merges it reads it from here

    def _fresh_table(self, f: Path) -> pa.Table | None:
        """A fresh file's table: as this store wrote it where the file is still that one, else read."""
        kept = self._written.pop(f, None)
        if kept is not None and kept[0] == file_stamp(f):
            return kept[1]
        return self._read_or_quarantine(f)

    # --- reading
    def files(self, folder: Path) -> list[Path]:
        return sorted(p for p in folder.glob("*.parquet") if not p.name.startswith((".", "_"))) if folder.is_dir() else []

    def read_table(
        self, name: str, columns: list[str] | None = None, where: pc.Expression | None = None, dictionaries: bool = False
    ) -> tuple[pa.Table | None, int]:
        """Every visible file of one table (`runs` or `curves`) as one table with the union of their
        columns (`columns`: only those, where present) and rows (`where`: only those it holds, as the
        files are scanned), and how many files; None when there is none. `dictionaries`: string columns
        but run_id read dictionary-encoded (a study's strings repeat: a million runs' task names are
        four values, not a million copies). A read never writes, so a
        read-only store reads too: it waits for a compaction in progress (a shared lock), reads an
        interrupted one as it stands (the files it moved aside count until its part exists), and
        skips an unreadable file with a warning naming it (a write quarantines it)."""
        skipped: set[Path] = set()
        for _attempt in range(5):
            with self._shared_lock():
                files = [f for f in self.files(self.root / name) + self.moved_aside(name) if f not in skipped]
            if not files:
                return None, 0
            try:
                scan = ds.ParquetFragmentScanOptions(**CHECKED_READS)
                checked = ds.ParquetFileFormat(default_fragment_scan_options=scan)
                factory = ds.FileSystemDatasetFactory(pafs.LocalFileSystem(), [str(f) for f in files], checked)
                schema = factory.inspect(promote_options="permissive")  # every file's schema, unified
                present = [c for c in columns if c in schema.names] if columns else None
                if dictionaries:
                    strings = [f.name for f in schema if f.name != "run_id" and f.type in (pa.string(), pa.null())]
                    read = ds.ParquetReadOptions(dictionary_columns=strings)
                    encoded = ds.ParquetFileFormat(read_options=read, default_fragment_scan_options=scan)
                    factory = ds.FileSystemDatasetFactory(pafs.LocalFileSystem(), [str(f) for f in files], encoded)
                    schema = pa.schema([f.with_type(pa.dictionary(pa.int32(), pa.string())) if f.name in strings else f for f in schema])
                return factory.finish(schema).to_table(columns=present, filter=where), len(files)  # rows in file order
            except FileNotFoundError:  # a compaction moved a file between the listing and the read: list again
                continue
            except (pa.ArrowInvalid, pa.ArrowTypeError, OSError):
                for f in files:
                    try:
                        check_results_file(f, pq.read_table(f, **CHECKED_READS))
                    except FileNotFoundError:
                        continue
                    except (pa.ArrowInvalid, pa.ArrowTypeError, OSError) as exc:
                        skipped.add(f)
                        warnings.warn(f"unreadable results file {f} skipped ({exc}); its runs count as missing", stacklevel=3)
        raise RuntimeError(f"{self.root / name}: its files kept changing while being read")

    @contextmanager
    def _shared_lock(self) -> Iterator[None]:
        """Readers share the compaction lock (a compactor holds it alone); where no compaction ever
        ran there is no lock file, and a reader creates none."""
        try:
            handle = open(self.root / ".lock")  # noqa: SIM115 - read-only: works on a read-only store
        except OSError:
            yield
            return
        with handle:
            fcntl.flock(handle, fcntl.LOCK_SH)
            try:
                yield
            finally:
                fcntl.flock(handle, fcntl.LOCK_UN)

    def moved_aside(self, name: str) -> list[Path]:
        """Files of `name` that an interrupted compaction moved into `.compacting/` and whose part
        was never committed: they are still the store's (recovery puts them back)."""
        if not self._compacting.is_dir():
            return []
        out = []
        for batch in sorted(self._compacting.iterdir()):
            moved = batch / name
            if moved.is_dir() and not (self.root / name / f"part-{batch.name}.parquet").exists():
                out += sorted(p for p in moved.glob("*.parquet") if not p.name.startswith((".", "_")))
        return out

    def _read_or_quarantine(self, f: Path, columns: list[str] | None = None) -> pa.Table | None:
        """The file's table; None if it is gone or unreadable (then moved into quarantine/, with a warning)."""
        try:
            return check_results_file(f, pq.read_table(f, columns=columns, **CHECKED_READS))
        except FileNotFoundError:
            return None
        except (pa.ArrowInvalid, pa.ArrowTypeError, OSError) as exc:
            target = self.root / "quarantine" / f.parent.name / f.name
            target.parent.mkdir(parents=True, exist_ok=True)
            os.replace(f, target)
            warnings.warn(f"unreadable results file {f} moved to {target} ({exc}); its runs count as missing", stacklevel=4)
            return None

    def read_runs(self, columns: list[str] | None = None) -> pa.Table:
        """Every committed run once: its latest row (a retried run), else its first (a fresh file left
        over from an interrupted compaction repeats a row already in a part)."""
        wanted = None if columns is None else list(dict.fromkeys([*columns, "finished_at"]))
        table, _ = self.read_table("runs", wanted)
        if table is None:
            return pa.table({"run_id": pa.array([], pa.string())})
        table = latest_rows(table)
        return table.select([c for c in columns if c in table.column_names]) if columns else table

    @property
    def imported_from(self) -> str | None:
        """The marl-eval file an imported store was made from (analysis.marl_eval.import_store);
        None for a store of ours, or no store. Its rows are another trainer's: no sweep adds to it."""
        formats = self.indexed("runs", ("source_format",))
        if formats is None or "source_format" not in formats.column_names or set(formats.column("source_format").to_pylist()) != {IMPORTED}:
            return None
        return self.read_runs(["run_id", "imported_from"]).column("imported_from")[0].as_py()

    def statuses(self, extra: tuple[str, ...] = (), curves: bool = True) -> dict[str, dict[str, Any]]:
        """run_id -> {status, code_version, *extra} of every committed run. A finished run of ours
        (ok or diverged) whose curves the store has lost (a curves part damaged, cut short or
        deleted) is not committed any more: it counts as missing, so a sweep trains it again
        (`curves=False`: not looked for, where only failed runs' rows are wanted). Read through the
        store's index (`indexed`) where the columns asked for are those it keeps."""
        wanted = list(dict.fromkeys(["run_id", "status", "code_version", "source_format", *extra]))
        if set(wanted) <= set(INDEXED):
            indexed = self.indexed("runs", (*wanted, "finished_at"))
            table = latest_rows(indexed) if indexed is not None else pa.table({"run_id": pa.array([], pa.string())})
        else:
            table = self.read_runs(wanted)
        out = {r.pop("run_id"): r for r in table.select([c for c in wanted if c in table.column_names]).to_pylist()}
        finished = {i for i, r in out.items() if curves and r["status"] in ("ok", "diverged") and not r.get("source_format")}
        curves = self.indexed("curves", ("run_id",)) if finished else None
        lost = finished - (set(pc.unique(curves.column("run_id")).to_pylist()) if curves is not None else set())
        if lost:
            said = f"{self.root}: {len(lost)} finished runs have no curves here (a curves file lost); they count as missing"
            warnings.warn(said, stacklevel=2)
        for r in out.values():
            r.pop("source_format", None)
        return {i: r for i, r in out.items() if i not in lost} if lost else out

    def indexed(self, name: str, columns: tuple[str, ...]) -> pa.Table | None:
        """`columns` (of INDEXED) of every visible file of table `name`, one row per run and file
        (curves: each run once per file), with the `file` each came from, in file order; None when
        there is none. The store's index (`.index/<name>.parquet`) holds them per file, keyed by
        its name, size, mtime and inode, so a status, plan or resume of a large study reads only
        the files committed or compacted since; a stale, missing or damaged index is rebuilt from
        the files (it is a cache of them: a kill -9 mid-update leaves either index, both valid)."""
        if not set(columns) <= set(INDEXED):
            raise ValueError(f"indexed: {sorted(set(columns) - set(INDEXED))} are not kept in the index")
        keep = tuple(dict.fromkeys(["run_id", *columns]))
        for _attempt in range(5):
            with self._shared_lock():
                files = self.files(self.root / name) + self.moved_aside(name)
            if not files:
                return None
            try:
                return self.index.rows(name, files, keep)
            except FileNotFoundError:  # a compaction moved a file between the listing and the read: list again
                continue
        raise RuntimeError(f"{self.root / name}: its files kept changing while being read")

    def _parts_holding(self, folder: Path, files: list[Path], ids: set[str]) -> tuple[set[str], set[str]]:
        """Of the parts among `files` (the folder's parts: the index written back keeps them), those
        the store's index knows, and those of them holding any of `ids`, from the index (a part's
        ids are read once, when first indexed), so a compaction reads only the parts it merges:
        linear over a study, not quadratic."""
        table = self.index.rows(folder.name, files, ("run_id", "file"), write_back=False)
        if table is None:  # no part readable
            return set(), set()
        named = {f: Path(f).name for f in pc.unique(table.column("file")).to_pylist()}
        holding = table.filter(pc.is_in(table.column("run_id"), value_set=pa.array(sorted(ids), pa.string()))).column("file")
        known = {name for name in named.values() if name.startswith("part-")}
        return known, {named[f] for f in pc.unique(holding).to_pylist()} & known

    def bytes_per_run(self) -> float:
        """What one committed run takes on disk here (its runs and curves files, before compaction), on average."""
        files = [f for d in (self.runs_dir, self.curves_dir) for f in self.files(d) if not f.name.startswith("part-")]
        runs = max(1, len([f for f in files if f.parent == self.runs_dir]))
        return sum(f.stat().st_size for f in files) / runs if files else 0.0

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
        for folder in (self.runs_dir, self.curves_dir):  # a compactor's hidden part left by a crash before its batch folder
            for orphan in folder.glob(".part-*.tmp") if folder.is_dir() else []:
                if not (self._compacting / orphan.name[len(".part-") : -len(".tmp")]).exists():
                    orphan.unlink(missing_ok=True)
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
        """Merge fresh files (and with `merge_parts`, the parts too) into one part per table, then
        parts of one tier into one; returns the number of files merged per table. `min_files=0`:
        the tiers are merged even where no fresh file is there."""
        with self._lock():
            self._recover()
            return {folder.name: self._compact(folder, min_files, merge_parts) for folder in (self.runs_dir, self.curves_dir)}

    def _compact(self, folder: Path, min_files: int, merge_parts: bool) -> int:
        """This table's fresh files (and with `merge_parts` its parts) into one part, then parts of one
        tier into one (`_merge_tiers`). A fresh file is a run's latest commit (a file is named by its
        run id, and a commit replaces it whole), so a run it holds that a part holds too was run again
        (--retry-failed, a lost run retried): the part is rewritten without that run's older rows, as
        reads take the latest row."""
        files = self.files(folder)
        fresh = [f for f in files if not f.name.startswith("part-")]
        if len(fresh if not merge_parts else files) < min_files:
            return 0
        fresh_tables = {f: t for f in fresh if (t := self._fresh_table(f)) is not None}  # unreadable: quarantined
        rerun = {i for t in fresh_tables.values() for i in t.column("run_id").to_pylist()}
        tables, read = [], list(fresh_tables)
        parts = [f for f in files if f.name.startswith("part-")]
        # from the index: no part read to learn its ids (the fresh files are not indexed: they are merged now)
        known, holding = self._parts_holding(folder, parts, rerun) if parts and not merge_parts else (set(), set())
        for f in parts:
            if not merge_parts and f.name not in known:  # the index could not read it: read here, quarantined if unreadable
                ids = self._read_or_quarantine(f, ["run_id"])
                if ids is None:
                    continue
                holding |= {f.name} if rerun & set(ids.column("run_id").to_pylist()) else set()
            if not (merge_parts or f.name in holding):
                continue
            table = self._read_or_quarantine(f)
            if table is None:
                continue
            read.append(f)
            keep = pc.invert(pc.is_in(table.column("run_id"), value_set=pa.array(sorted(rerun), pa.string())))
            tables.append(table.filter(keep))
        tables += fresh_tables.values()
        part = self._replace(folder, tables, read)
        if merge_parts:
            return len(read)
        return len(read) + self._merge_tiers(folder, [f for f in parts if f not in read] + ([part] if part else []))

    def _merge_tiers(self, folder: Path, parts: list[Path]) -> int:
        """Merge FANOUT parts of one tier (a part of r runs is in tier floor(log_FANOUT r)) into one
        of the next, lowest tier first, until no tier holds FANOUT parts that together are within
        MAX_MERGE_CELLS. A study then keeps a few parts per tier (a million runs' runs in tens of
        files, where a read opens each at a few ms), and each run is rewritten once per tier it
        climbs: the compactions of a study cost O(n log n), not one rewrite of everything each time."""
        merged, parts = 0, [f for f in parts if f.exists()]  # not one quarantined meanwhile
        while len(parts) >= FANOUT:
            self.index.rows(folder.name, parts, ("run_id",), write_back=False)  # each readable part's rows held by the index
            tiers: dict[int, list[tuple[int, Path]]] = {}
            for f in parts:
                if (entry := self.index.entry(f)) is not None:
                    stamp, rows = entry  # a curves part's index rows are its runs, too: one per run
                    tiers.setdefault(_tier(rows.num_rows), []).append((stamp[0], f))
            smallest = [sorted(g)[:FANOUT] for _, g in sorted(tiers.items()) if len(g) >= FANOUT]
            group = next(([f for _, f in g] for g in smallest if sum(_cells(f) for _, f in g) <= MAX_MERGE_CELLS), None)
            if group is None:
                break
            read = {f: t for f in group if (t := self._read_or_quarantine(f)) is not None}  # unreadable: quarantined
            part = self._replace(folder, list(read.values()), list(read))
            merged += len(read)
            parts = [f for f in parts if f not in group] + ([part] if part else [])
        return merged

    def _replace(self, folder: Path, tables: list[pa.Table], sources: list[Path]) -> Path | None:
        """One part of `tables` in place of the files `sources` (what they held, less any rows left
        out of `tables`), committed atomically: the sources are moved aside into a batch folder, then
        the part appears under the batch's name (the commit), then the batch folder goes; a crash
        between is finished or undone by `_recover`. Returns the part (None: nothing left to keep)."""
        tables = [t for t in tables if t.num_rows]
        if not tables:
            for f in sources:
                f.unlink()
            return None
        batch = uuid.uuid4().hex[:12]
        hidden = folder / f".part-{batch}.tmp"
        merged = pa.concat_tables(tables, promote_options="permissive")
        if folder == self.runs_dir:
            merged = latest_rows(merged)  # merged parts of an older store may repeat a run
        with open(hidden, "wb") as sink:
            pq.write_table(merged, sink, write_page_checksum=True)
            sink.flush()
            os.fsync(sink.fileno())
        os.chmod(hidden, SHARED_MODE)
        moved = self._compacting / batch / folder.name
        moved.mkdir(parents=True)
        for f in sources:
            os.replace(f, moved / f.name)
        part = folder / f"part-{batch}.parquet"
        os.replace(hidden, part)  # the commit of the compaction
        shutil.rmtree(self._compacting)  # only this compactor (it holds the lock) has anything there
        for f in sources:
            self.index.forget(f)
        self.index.remember(folder.name, str(part.relative_to(self.root)), file_stamp(part), merged)  # its next compaction reads no part
        return part
