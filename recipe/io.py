"""Writing files atomically (a reader never sees a half-written file), and rows to Parquet."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq


def _shared_mode() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


SHARED_MODE = _shared_mode()  # what open() would give a new file: collaborators sharing a store can read it (mkstemp gives 0600)


def atomic_write(path: str | Path, write: Callable[[str], None]) -> Path:
    """`write(tmp)` under a hidden temporary name in the same folder, flushed to disk, then renamed
    over `path`: a crash or a power loss leaves the old file or the new one, never half of one.
    `write` writes into the file at `tmp` (it is flushed through the descriptor that made it), never
    renames another over it."""
    return atomic_writes([(path, write)])[0]


def atomic_writes(writes: list[tuple[str | Path, Callable[[str], None]]]) -> list[Path]:
    """`atomic_write` of several files: every one written, then every one flushed, then renamed in
    order (a run's curves before its row, the commit). Flushing them together costs about one flush:
    a flush after each made the next file's creation wait for the journal (a third of a commit)."""
    staged, fds = [], []
    try:
        for path, write in writes:
            path = Path(path)
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
            fds.append(fd)  # kept open to flush it: what `write` wrote through its own is the same file's
            staged.append((path, tmp))
            write(tmp)
        for fd in fds:
            os.fsync(fd)
            os.fchmod(fd, SHARED_MODE)
        for path, tmp in staged:
            os.replace(tmp, path)
    except BaseException:
        for _, tmp in staged:
            Path(tmp).unlink(missing_ok=True)
        raise
    finally:
        for fd in fds:
            os.close(fd)
    return [path for path, _ in staged]


def rows_table(rows: list[dict[str, Any]]) -> pa.Table:
    """Every column any row has (evaluation columns appear only on evaluation rows); from_pylist
    alone would take the columns of the first row."""
    columns = dict.fromkeys(key for row in rows for key in row)
    return pa.table({k: [row.get(k) for row in rows] for k in columns})


# A run's own file (a row, or its curves) is merged into a part by the next compaction: written plain
# (no statistics, dictionaries or compression), in a third less time, since a study writes one per run.
FRESH = {"write_statistics": False, "use_dictionary": False, "compression": "none"}


def write_parquet_atomic(table: pa.Table, path: str | Path, **options: Any) -> Path:
    return write_parquets_atomic([(table, path)], **options)[0]


def write_parquets_atomic(tables: list[tuple[pa.Table, str | Path]], **options: Any) -> list[Path]:
    def writer(table: pa.Table) -> Callable[[str], None]:
        def write(tmp: str) -> None:
            # buffered: one system call, where a path is written two per column (a runs row: 320, 1 ms on an AMD EPYC)
            with pa.output_stream(tmp, compression=None, buffer_size=1 << 20) as sink:
                pq.write_table(table, sink, write_page_checksum=True, **options)  # see CHECKED_READS

        return write

    return atomic_writes([(path, writer(table)) for table, path in tables])


# Parquet's page checksums (CRC32 of every data page), written by every writer of the store and
# verified by every read of it: a flipped byte in a part's data reads as an error (the part is then
# skipped, quarantined by the next write and its runs trained again), not as a changed value.
CHECKED_READS = {"page_checksum_verification": True}
