"""Real Ray, real processes: a driver killed with SIGKILL mid-study and started again ends with every
run in the store exactly once; a worker killed mid-run is retried."""

import json
import os
import signal
import subprocess
import time

import pyarrow.dataset as ds
import pytest

from jobs.store import ResultsStore
from tests.test_train import _recipe

pytestmark = pytest.mark.slow
SPEC = """
name: kill
fixed: {task: two_step_game, num_updates: %d, log_every: 100, eval_every: 1000}
grid: {decomposition: [mix, vdn]}
seeds: %d
resources: {cpus: 1}
"""


def _spec(tmp_path, updates: int, seeds: int):
    path = tmp_path / "kill.yaml"
    path.write_text(SPEC % (updates, seeds))
    return path


def _committed(store) -> list[str]:
    return ResultsStore(store).read_runs(["run_id"]).column("run_id").to_pylist()


def _start(spec, store) -> subprocess.Popen:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    cmd = [*_recipe(), "sweep", "run", str(spec), "--results", str(store), "--no-progress"]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=env, start_new_session=True)


def _wait(predicate, timeout: float) -> None:
    end = time.time() + timeout
    while not predicate():
        assert time.time() < end, "timed out"
        time.sleep(0.2)


def test_driver_killed_with_sigkill_then_rerun_ends_with_every_run_once(tmp_path):
    spec, store = _spec(tmp_path, updates=300, seeds=4), tmp_path / "store"  # 8 runs, ~2 s each
    driver = _start(spec, store)
    _wait(lambda: len(_committed(store)) >= 2, timeout=240)
    os.killpg(driver.pid, signal.SIGKILL)  # the driver and everything in its session
    driver.wait()
    assert 2 <= len(_committed(store)) < 8
    again = _start(spec, store)
    out, _ = again.communicate(timeout=600)
    summary = json.loads(out.strip().splitlines()[-1])
    assert summary["done"] == 8 and summary["missing"] == 0
    rows = ds.dataset(store / "runs", format="parquet").to_table(columns=["run_id", "status", "niceness"]).to_pylist()
    assert len(rows) == 8 == len({r["run_id"] for r in rows}) and all(r["status"] == "ok" for r in rows)
    assert {r["niceness"] for r in rows} == {str(os.nice(0))}  # Ray's workers at the driver's priority, not nice 15
    assert not [p for p in (store / "runs").iterdir() if p.name.startswith(".")]  # no half-written files left visible


def test_a_worker_killed_mid_run_is_retried(tmp_path):
    spec, store = _spec(tmp_path, updates=1500, seeds=1), tmp_path / "store"  # 2 runs, ~8 s each
    driver = _start(spec, store)
    running = store / ".running"
    _wait(lambda: running.is_dir() and any(running.iterdir()), timeout=240)
    victim = next(running.iterdir())
    time.sleep(1.0)
    os.kill(int(victim.read_text()), signal.SIGKILL)
    out, _ = driver.communicate(timeout=600)
    summary = json.loads(out.strip().splitlines()[-1])
    assert summary["done"] == 2 and summary["ok"] == 2 and summary.get("lost", 0) == 0
    assert victim.name in _committed(store)


def test_rays_own_start_up_lines_stay_out_of_the_terminal(tmp_path):
    # A new HOME has no ~/.ray/auth_token: Ray's core then prints "Generated new authentication token".
    spec, store = _spec(tmp_path, updates=20, seeds=1), tmp_path / "store"
    from recipe.data.meta import cache_dir

    env = {**os.environ, "OMP_NUM_THREADS": "1", "HOME": str(tmp_path / "home"), "RECIPE_DATA_DIR": str(cache_dir())}
    cmd = [*_recipe(), "sweep", "run", str(spec), "--results", str(store), "--no-progress"]
    done = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "authentication token" in (store / ".ray.log").read_text()
    assert "authentication token" not in done.stderr and "kill: 2 runs" in done.stderr  # the sweep's own lines stay


@pytest.mark.parametrize("resources", ["{cpus: 64}", "{gpus: 1}"])
def test_a_run_no_ray_node_can_hold_is_refused_in_one_line_not_queued_forever(tmp_path, resources):
    """Ray would queue such a task forever without a word (issue 41, fault 4); the sweep says why, exit 2.
    (A machine with a GPU passes `gpus: 1`: that case then trains, which is right.)"""
    if "gpus" in resources:
        import torch

        if torch.cuda.is_available():
            pytest.skip("this machine has a GPU: gpus: 1 is feasible here")
    spec = tmp_path / "spec.yaml"
    spec.write_text(f"name: t\nfixed: {{task: two_step_game, num_updates: 50}}\ngrid: {{decomposition: [mix]}}\nresources: {resources}\n")
    proc = subprocess.run(
        [*_recipe(), "sweep", "run", str(spec), "--results", str(tmp_path / "r"), "--no-progress"],
        capture_output=True,
        text=True,
        timeout=240,
    )
    lines = [line for line in proc.stderr.strip().splitlines() if line.startswith("recipe sweep run:")]
    assert proc.returncode == 2 and len(lines) == 1 and "no run would ever start" in lines[0], proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr


def test_an_address_where_no_cluster_answers_is_refused_in_one_line(tmp_path):
    """Issue 41, fault 4: an unreachable --address hung with no message. A port that refuses is said
    at once; an address Ray cannot join is said when Ray gives up (Ray's own retries), both in one line, exit 2."""
    spec = tmp_path / "spec.yaml"
    spec.write_text("name: t\nfixed: {task: two_step_game, num_updates: 50}\n")
    cmd = [*_recipe(), "sweep", "run", str(spec), "--results", str(tmp_path / "r"), "--no-progress", "--address", "127.0.0.1:1"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    lines = [line for line in proc.stderr.strip().splitlines() if line.startswith("recipe sweep run:")]
    assert proc.returncode == 2 and len(lines) == 1 and "--address 127.0.0.1:1: nothing answers there" in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr


def test_embedded_ray_that_cannot_start_under_a_memory_limit_is_said_in_one_line(tmp_path):
    """Issue 41, fault 11: under a 3 GB address-space limit embedded Ray's node times out at startup
    (that was a traceback), or its threads fail and it aborts the process (a fresh plan leaves it less
    room). Now it is refused before it starts: one line naming the limit and the serial executor, exit 2."""
    import resource

    spec = tmp_path / "spec.yaml"
    spec.write_text("name: t\nfixed: {task: two_step_game, num_updates: 50}\n")
    limit = 3_000_000_000
    proc = subprocess.run(
        [*_recipe(), "sweep", "run", str(spec), "--results", str(tmp_path / "r"), "--no-progress"],
        capture_output=True, text=True, timeout=300,
        preexec_fn=lambda: resource.setrlimit(resource.RLIMIT_AS, (limit, limit)),
    )  # fmt: skip
    lines = [line for line in proc.stderr.strip().splitlines() if line.startswith("recipe sweep run:")]
    if proc.returncode == 0:
        pytest.skip("embedded Ray started under the limit on this machine")
    assert proc.returncode == 2 and len(lines) == 1 and "embedded Ray did not start" in lines[0], proc.stderr[-2000:]
    assert "--executor serial" in lines[0] and "Traceback" not in proc.stderr
