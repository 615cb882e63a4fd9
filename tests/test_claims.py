"""Claims with real processes: two drivers on one results folder split the study (each run trained
once), a claim whose driver died is taken over (at once on this host, after the TTL elsewhere),
and a committed run's claim never expires."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

from jobs.claims import Claims
from jobs.store import ResultsStore
from tests.test_train import _recipe

RUNS = 24
SPEC = f"name: two\nfixed: {{task: two_step_game, num_updates: 150, log_every: 50, eval_every: 150}}\nseeds: {RUNS}\n"


def test_two_drivers_on_one_folder_train_each_run_once(tmp_path):
    spec, root = tmp_path / "two.yaml", tmp_path / "store"
    spec.write_text(SPEC)
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    cmd = [*_recipe(), "sweep", "run", str(spec), "--results", str(root), "--executor", "serial", "--no-progress"]
    drivers = [subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env) for _ in range(2)]
    summaries = []
    for driver in drivers:
        out, err = driver.communicate(timeout=600)
        assert driver.returncode == 0, err[-2000:]
        summaries.append(json.loads(out.strip().splitlines()[-1]))
    trained = [s["ran"] for s in summaries]
    assert sum(trained) == RUNS and min(trained) > 0, trained  # split, none twice
    assert len(ResultsStore(root).read_runs(["run_id"])) == RUNS
    left = sorted(p.name for p in (root / ".claims").iterdir())
    assert len(left) == 2 and all(n.startswith("_done-") for n in left), left  # one batch per driver, no file per run


def test_done_claims_are_lines_in_one_batch_and_stay_done(tmp_path):
    first, second = Claims(tmp_path), Claims(tmp_path)
    for run_id in ("a", "b"):
        assert first.take(run_id)
        first.done(run_id)
    assert first.take("c")  # still running: a file of its own
    assert sorted(p.name for p in (tmp_path / ".claims").iterdir()) == ["_done-" + first.owner["id"] + ".log", "c"]
    assert not second.take("a") and not (tmp_path / ".claims" / "a").exists()  # in a batch is done: the claim is given back
    assert not second.take("c")
    assert second.done_at("b") is not None and second.done_at("d") is None
    assert second.take("b", again=True)  # retried on purpose
    with open(tmp_path / ".claims" / f"_done-{first.owner['id']}.log", "a") as f:
        f.write("d 12")  # a line cut by a crash mid-append: not read, so d is not done
    assert second.take("d") and second.done_at("d") is None


def test_a_crash_between_the_batch_line_and_the_claims_removal_leaves_the_run_done(tmp_path):
    """kill -9 after done()'s append, before its unlink: the claim file says running, by a dead
    driver of this host; the next driver takes the stale claim over and then finds the run done."""
    first = Claims(tmp_path)
    assert first.take("a")
    claim = (tmp_path / ".claims" / "a").read_text()
    first.done("a")
    stale = json.loads(claim) | {"pid": _dead_pid()}
    (tmp_path / ".claims" / "a").write_text(json.dumps(stale))
    second = Claims(tmp_path)
    assert not second.take("a") and not (tmp_path / ".claims" / "a").exists()
    assert second.done_at("a") is not None and second.take("a", again=True)


def test_an_older_stores_done_claim_files_read_as_done_and_fold(tmp_path):
    claims = tmp_path / ".claims"
    claims.mkdir()
    (claims / "a").write_text(json.dumps({"host": "elsewhere", "pid": 1, "id": "z", "state": "done"}))
    old = time.time() - 3600
    os.utime(claims / "a", (old, old))
    reader = Claims(tmp_path)
    assert not reader.take("a") and reader.done_at("a") == old
    assert reader.fold() == 1 and not (claims / "a").exists()
    assert Claims(tmp_path).done_at("a") == old


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_stale_claims_expire_and_done_ones_do_not(tmp_path):
    mine, other = Claims(tmp_path, ttl=2.0), Claims(tmp_path, ttl=2.0)
    assert mine.take("a") and not other.take("a")  # a live driver's claim holds
    dead = tmp_path / ".claims" / "b"
    dead.write_text(json.dumps({"host": mine.owner["host"], "pid": _dead_pid(), "id": "x", "state": "running"}))
    assert other.take("b")  # its driver on this host is gone: taken at once
    far = tmp_path / ".claims" / "c"
    far.write_text(json.dumps({"host": "another-node", "pid": 1, "id": "y", "state": "running"}))
    assert not other.take("c")  # another machine's driver may be alive: wait for its heartbeat to stop
    old = time.time() - 10
    os.utime(far, (old, old))
    assert other.take("c")  # no heartbeat for longer than the TTL
    mine.done("a")
    assert not other.take("a") and other.take("a", again=True)  # done stays done, unless retried on purpose
    other.stop()
    assert not (tmp_path / ".claims" / "b").exists()  # given back when the driver stops


def test_a_run_past_its_timeout_is_stopped_and_stored_as_failed(tmp_path):
    """resources.timeout_s: the run (100,000 updates, minutes) is stopped after 3 s, stored as failed
    with `timeout` as its error, and the driver finishes; serial (SIGALRM) and Ray (the worker killed)."""
    spec = tmp_path / "slow.yaml"
    spec.write_text(
        "name: slow\nfixed: {task: two_step_game, num_updates: 100000, log_every: 1000, eval_every: 100000}\nresources: {timeout_s: 3}\n"
    )
    for executor in ("serial", "ray"):
        root = tmp_path / executor
        start = time.time()
        cmd = [*_recipe(), "sweep", "run", str(spec), "--results", str(root), "--executor", executor, "--no-progress"]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env={**os.environ, "OMP_NUM_THREADS": "1"})
        assert proc.returncode == 3 and time.time() - start < 120, proc.stderr[-2000:]
        summary = json.loads(proc.stdout.strip().splitlines()[-1])
        assert summary["failed"] == 1 and summary["failures"][0]["error"].startswith("timeout: stopped after resources.timeout_s = 3 s")


def test_sweep_compact_folds_every_old_done_claim(tmp_path):
    from recipe.cli import main

    (tmp_path / "runs").mkdir()
    claims = tmp_path / ".claims"
    claims.mkdir()
    old = time.time() - 3600
    for run_id, state in (("a", "done"), ("b", "done"), ("c", "running")):
        (claims / run_id).write_text(json.dumps({"host": "elsewhere", "pid": 1, "id": "z", "state": state}))
        os.utime(claims / run_id, (old, old))
    (claims / "d").write_text(json.dumps({"host": "elsewhere", "pid": 1, "id": "z", "state": "done"}))  # just done: left
    assert main(["sweep", "compact", str(tmp_path)]) == 0
    assert sorted(p.name for p in claims.iterdir() if not p.name.startswith("_done-")) == ["c", "d"]
    reader = Claims(tmp_path)
    assert reader.done_at("a") == reader.done_at("b") == old and not reader.take("a")
