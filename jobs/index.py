"""The store's run index (`<results>/.index/<table>.parquet`): per results file, the columns that
status, plan, resume and compaction read (INDEXED; for curves, each file's runs and whether one
repeats a step there), keyed by the file's name, size, mtime and inode. It is a cache of the files:
a stale, missing or damaged index is rebuilt from them, and a kill -9 mid-update leaves either
index, both valid. One `FileIndex` per store object also keeps the rows it has read or been given
(`remember`: a part its store just wrote), so a driver's compactions read no part to learn its runs.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from recipe.io import CHECKED_READS, write_parquet_atomic

# The columns the store's index keeps per file (what status, plan, resume and compaction read).
INDEXED = (
    "run_id", "status", "code_version", "source_format", "finished_at", "dataset_version", "dataset_checksum", "attempts", "error",
    "file", "repeats",
)  # fmt: skip


def check_results_file(f: Path, table: pa.Table) -> pa.Table:
    """`table` as read from `f`, if it is a results file: its rows keyed by a string run_id."""
    if "run_id" not in table.schema.names or not pa.types.is_string(table.schema.field("run_id").type):
        raise pa.ArrowTypeError(f"{f.name} has no string run_id column: not a file of this store")
    return table


def file_stamp(f: Path) -> tuple:
    st = f.stat()
    return (st.st_size, st.st_mtime_ns, st.st_ino)


def curve_runs(table: pa.Table) -> pa.Table:
    """The runs a curves file holds, once each, and whether a run's rows there repeat a step (its
    curves twice in one file: a merge of parts from before compaction kept runs once)."""
    runs = pc.unique(table.column("run_id"))
    if "step" not in table.column_names:
        return pa.table({"run_id": runs, "repeats": pa.array([False] * len(runs))})
    counts = table.group_by(["run_id", "step"]).aggregate([("step", "count")])
    repeated = pc.filter(counts.column("run_id"), pc.greater(counts.column("step_count"), 1)).combine_chunks()
    return pa.table({"run_id": runs, "repeats": pc.is_in(runs, value_set=repeated)})


def _group_starts(files: pa.ChunkedArray) -> dict[str, tuple[int, int]]:
    """file -> (first row, rows) of an index whose rows are grouped by file."""
    encoded = files.combine_chunks().dictionary_encode()
    codes, names = encoded.indices.to_numpy(zero_copy_only=False), encoded.dictionary.to_pylist()
    _, first, counts = np.unique(codes, return_index=True, return_counts=True)  # codes in order of first appearance
    return {names[c]: (int(first[c]), int(counts[c])) for c in range(len(names))}


class FileIndex:
    def __init__(self, root: Path):
        self.root = root
        self._entries: dict[str, tuple[tuple, pa.Table]] = {}  # file -> (stamp, index rows) seen by this object
        self._on_disk: dict[str, set[str]] = {}  # table -> the files its index on disk holds, where this object read or wrote it

    def entry(self, f: Path) -> tuple[tuple, pa.Table] | None:
        """The stamp and index rows this object holds for `f` (after `rows` asked of it), or None."""
        return self._entries.get(str(f.relative_to(self.root)))

    def forget(self, f: Path) -> None:
        self._entries.pop(str(f.relative_to(self.root)), None)

    def rows(self, name: str, files: list[Path], columns: tuple[str, ...], write_back: bool = True) -> pa.Table | None:
        """`ResultsStore.indexed` over `files`; `write_back` false: the index is read, never rewritten (a
        compaction asks of its parts alone, and the next read indexes what it merged). What this
        store object has indexed or compacted it keeps (`_entries`), so a driver's compactions read
        neither the index nor a part again: each costs what it merges, not what the study holds."""
        index_file = self.root / ".index" / f"{name}.parquet"
        parts, keys, fresh, on_disk = [], set(), False, None
        for f in files:
            key = str(f.relative_to(self.root))
            keys.add(key)
            stamp = file_stamp(f)
            entry = self._entries.get(key)
            if entry is None or entry[0] != stamp:
                if on_disk is None:
                    on_disk = self._read_index(index_file)
                    self._on_disk[name] = set(on_disk)
                entry = on_disk.get(key)
            if entry is not None and entry[0] == stamp and (name != "curves" or "repeats" in entry[1].column_names):
                self._entries[key] = entry  # unchanged since indexed (an index from before `repeats`: read again)
                parts.append(entry[1])
                continue
            table = self._read(f, ["run_id", "step"] if name == "curves" else [c for c in INDEXED if c not in ("file", "repeats")])
            if table is None:
                continue
            parts.append(self.remember(name, key, stamp, table))
            fresh = True
        for gone in [k for k in self._entries if k not in keys and Path(k).parent.name == name]:
            del self._entries[gone]  # merged away, or deleted
        if not parts:
            return None
        merged = pa.concat_tables(parts, promote_options="permissive")
        if write_back and (fresh or self._on_disk.get(name) != keys):
            try:
                index_file.parent.mkdir(exist_ok=True)
                write_parquet_atomic(merged, index_file)
                self._on_disk[name] = keys
            except OSError:
                pass  # a read-only store: read, never written
        return merged.select([c for c in dict.fromkeys([*columns, "file"]) if c in merged.column_names])

    def _read_index(self, index_file: Path) -> dict[str, tuple[tuple, pa.Table]]:
        """The index on disk: file -> (its stamp, its rows); empty where there is none or it is damaged
        (then rebuilt from the files)."""
        try:
            index = pq.read_table(index_file, **CHECKED_READS)
        except (OSError, pa.ArrowInvalid):
            return {}
        if not {"file", "size", "mtime", "inode"} <= set(index.column_names):
            return {}
        out = {}
        for file, (start, length) in _group_starts(index.column("file")).items():
            rows = index.slice(start, length)
            out[file] = (tuple(rows.slice(0, 1).select(["size", "mtime", "inode"]).to_pylist()[0].values()), rows)
        return out

    def remember(self, name: str, key: str, stamp: tuple, table: pa.Table) -> pa.Table:
        """A file's index rows, from its table (a file read for the index, or a part this store just
        wrote), kept for this store object's next questions."""
        if name == "curves":
            table = curve_runs(table)
        else:
            table = table.select([c for c in INDEXED if c in table.column_names and c not in ("file", "repeats")])
        n = table.num_rows
        table = table.append_column("file", pa.array([key] * n, pa.string()))
        for col, value in zip(("size", "mtime", "inode"), stamp, strict=True):
            table = table.append_column(col, pa.array([value] * n, pa.int64()))
        self._entries[key] = (stamp, table)
        return table

    def _read(self, f: Path, columns: list[str]) -> pa.Table | None:
        """The columns of `columns` a file has; None (with a warning) if it cannot be read. A read
        never moves a file (a write quarantines it); a file gone since the listing raises."""
        try:
            schema = pq.read_schema(f)
            return check_results_file(f, pq.read_table(f, columns=[c for c in columns if c in schema.names], **CHECKED_READS))
        except FileNotFoundError:
            raise
        except (pa.ArrowInvalid, pa.ArrowTypeError, OSError) as exc:
            warnings.warn(f"unreadable results file {f} skipped ({exc}); its runs count as missing", stacklevel=5)
            return None
