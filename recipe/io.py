"""Writing a run's rows to Parquet, atomically (a reader never sees a half-written file)."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from recipe.train import RunResult


def write_run_parquet(result: RunResult, path: str | Path) -> Path:
    """One row per logged step, with run_id and status columns; the config and provenance are
    in the file's metadata."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    rows = [{"run_id": result.run_id, "status": result.status, **row} for row in result.rows]
    # Every column any row has (evaluation columns appear only on evaluation rows); from_pylist
    # alone would take the columns of the first row.
    columns = list(dict.fromkeys(key for row in rows for key in row))
    table = (
        pa.Table.from_pylist([{k: row.get(k) for k in columns} for row in rows])
        if rows
        else pa.table({"run_id": pa.array([], pa.string())})
    )
    meta = {
        b"recipe.config": json.dumps(result.config.model_dump()).encode(),
        b"recipe.provenance": json.dumps(result.provenance).encode(),
        b"recipe.status": result.status.encode(),
    }
    table = table.replace_schema_metadata({**(table.schema.metadata or {}), **meta})
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        pq.write_table(table, tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
