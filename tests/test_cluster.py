"""An existing Ray cluster (a head started with `ray start`, as a user has one): `recipe sweep run
--address` joins it, and `ray job submit` runs a spec on it; both commit to the same store."""

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from jobs.store import ResultsStore
from tests.test_train import _recipe

pytestmark = pytest.mark.slow
SPEC = """name: cluster
fixed: {task: two_step_game, num_updates: 40, log_every: 20, eval_every: 40}
grid: {decomposition: [mix, vdn]}
seeds: %d
"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _ray_cli() -> str:
    return str(Path(sys.executable).with_name("ray"))


@pytest.fixture
def head(tmp_path):
    port, dashboard = _free_port(), _free_port()
    cmd = [_ray_cli(), "start", "--head", "--block", f"--port={port}", "--num-cpus=2", "--disable-usage-stats",
           "--include-dashboard=true", "--dashboard-host=127.0.0.1", f"--dashboard-port={dashboard}"]  # fmt: skip
    env = {**os.environ, "RAY_ADDRESS": ""}
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True, env=env)
    end = time.time() + 120
    while subprocess.run([_ray_cli(), "status", f"--address=127.0.0.1:{port}"], capture_output=True).returncode != 0:
        assert time.time() < end and proc.poll() is None, "the Ray head did not start"
        time.sleep(1)
    yield f"127.0.0.1:{port}", f"http://127.0.0.1:{dashboard}"
    os.killpg(proc.pid, signal.SIGTERM)  # --block: the head stops its own processes (and only its own)
    proc.wait(timeout=60)
    current = Path("/tmp/ray/ray_current_cluster")  # `ray start`'s pointer for a later plain ray.init(): not to a dead head
    if current.is_file() and f":{port}" in current.read_text():
        current.unlink()


def test_sweep_run_joins_an_existing_cluster_and_ray_job_submit_runs_a_spec(tmp_path, head):
    address, dashboard = head
    spec, store = tmp_path / "cluster.yaml", tmp_path / "store"
    spec.write_text(SPEC % 1)
    out = subprocess.run([*_recipe(), "sweep", "run", str(spec), "--results", str(store), "--address", address, "--no-progress"],
                         capture_output=True, text=True, timeout=300, check=True)  # fmt: skip
    assert json.loads(out.stdout.strip().splitlines()[-1])["done"] == 2

    # A job on the head: the spec travels in the working dir; the store's absolute path stays put.
    spec.write_text(SPEC % 2)
    recipe = shutil.which("recipe") or str(Path(sys.executable).with_name("recipe"))
    job = [_ray_cli(), "job", "submit", f"--address={dashboard}", f"--working-dir={tmp_path}", "--",
           recipe, "sweep", "run", "cluster.yaml", "--results", str(store), "--no-progress"]  # fmt: skip
    out = subprocess.run(job, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
    assert '"ran": 2' in out.stdout and "succeeded" in out.stdout + out.stderr
    ids = ResultsStore(store).read_runs(["run_id"]).column("run_id").to_pylist()
    assert len(ids) == 4 == len(set(ids))
