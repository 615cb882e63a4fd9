"""Reads never write: on a read-only copy of a store (a read-only bind mount) that holds an
unreadable file and an interrupted compaction, `sweep plan`, `sweep status`, `report --out
elsewhere` and `analysis.load` read every good run, name the bad file, and write nothing."""

import json
import subprocess
import uuid

import pyarrow.parquet as pq
import pytest

from analysis import load
from tests.test_train import _recipe

SPEC = """
name: readonly
fixed: {task: two_step_game, num_updates: 20, log_every: 10, eval_every: 20, hidden_dim: 16, batch_sequences: 4, sequence_length: 5}
seeds: SEEDS
"""


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([*_recipe(), *args], capture_output=True, text=True, timeout=600)


@pytest.fixture
def read_only(tmp_path):
    """A read-only view of a folder: a bind mount remounted ro (root can write through chmod)."""
    view = tmp_path / "view"
    view.mkdir()
    mounted = []

    def mount(folder):
        ok = subprocess.run(["mount", "--bind", str(folder), str(view)], capture_output=True).returncode == 0
        if not ok or subprocess.run(["mount", "-o", "remount,bind,ro", str(view)], capture_output=True).returncode != 0:
            if ok:
                subprocess.run(["umount", str(view)])
            pytest.skip("no read-only bind mount here (needs root and mount rights)")
        mounted.append(view)
        return view

    yield mount
    for v in mounted:
        subprocess.run(["umount", str(v)], check=True)


def test_a_damaged_store_on_a_read_only_mount_reads_its_good_runs(tmp_path, read_only):
    spec, store = tmp_path / "readonly.yaml", tmp_path / "store"
    for seeds in ("2", "3"):  # two runs compacted into parts, then a third left fresh
        spec.write_text(SPEC.replace("SEEDS", seeds))
        run = _cli("sweep", "run", str(spec), "--results", str(store), "--executor", "serial", "--no-progress")
        assert run.returncode == 0, run.stderr
    # each sweep compacts at its end: the third run's part is the one with a single row
    (third,) = [p for p in (store / "runs").glob("part-*.parquet") if pq.read_metadata(p).num_rows == 1]
    batch = store / ".compacting" / uuid.uuid4().hex[:12] / "runs"  # a compaction killed after moving it aside
    batch.mkdir(parents=True)
    third.rename(batch / third.name)
    bad = store / "runs" / "0123456789abcdef.parquet"
    bad.write_bytes(b"PAR1 cut short")
    before = sorted(str(p.relative_to(store)) for p in store.rglob("*"))

    view = read_only(store)
    for command in ("plan", "status"):
        out = _cli("sweep", command, str(spec), "--results", str(view), "--json")
        assert out.returncode == 0, out.stderr
        assert json.loads(out.stdout.strip().splitlines()[-1])["done"] == 3
        assert "0123456789abcdef.parquet" in out.stderr and "Read-only" not in out.stderr
    with pytest.warns(UserWarning, match="0123456789abcdef.parquet"):
        res = load(view)
    assert len(res.runs) == 3 and set(res.curves["step"]) == {10, 20}
    report = _cli("report", str(view), "--out", str(tmp_path / "report"), "--spec", str(spec))
    assert report.returncode == 0, report.stderr
    assert (tmp_path / "report" / "index.html").is_file()
    assert sorted(str(p.relative_to(store)) for p in store.rglob("*")) == before  # nothing written, nothing moved
