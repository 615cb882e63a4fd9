"""The serial executor and the Parquet results store: every run committed once, a second run of a
finished spec runs nothing, an extended spec runs only its new cells, failures keep their
traceback, a packed sweep stores what solo runs would. (Ray and the kill -9 tests: test_ray.py.)"""

import json
import os
import subprocess

import numpy as np
import pyarrow.dataset as ds

from tests.test_train import _recipe

SPEC = """
name: tiny
fixed: {task: two_step_game, num_updates: 40, log_every: 20, eval_every: 40}
grid: {decomposition: [mix, vdn]}
seeds: {seeds}
"""


def _sweep(tmp_path, command: str, seeds: str) -> dict:
    spec = tmp_path / "tiny.yaml"
    spec.write_text(SPEC.replace("{seeds}", seeds))
    proc = subprocess.run(
        [
            *_recipe(),
            "sweep",
            command,
            str(spec),
            "--results",
            str(tmp_path / "store"),
            *(["--json"] if command in ("plan", "status") else ["--no-progress", "--executor", "serial"]),
        ],
        capture_output=True,
        text=True,
        timeout=600,
        check=True,
    )
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_run_resume_and_extend(tmp_path):
    assert _sweep(tmp_path, "plan", "1")["missing"] == 2
    first = _sweep(tmp_path, "run", "1")
    assert (first["ran"], first["ok"], first["done"]) == (2, 2, 2)
    assert _sweep(tmp_path, "run", "1")["ran"] == 0  # a finished spec runs nothing
    extended = _sweep(tmp_path, "run", "2")  # a new seed: only its cells run
    assert (extended["ran"], extended["done"]) == (2, 4)
    runs = ds.dataset(tmp_path / "store" / "runs", format="parquet").to_table().to_pylist()
    assert len(runs) == 4 == len({r["run_id"] for r in runs})
    assert {(r["decomposition"], r["seed"]) for r in runs} == {("mix", 0), ("vdn", 0), ("mix", 1), ("vdn", 1)}
    assert all(r["status"] == "ok" and r["code_version"] and r["dataset_checksum"] and r["best_eval_return_mean"] >= 0 for r in runs)
    curves = ds.dataset(tmp_path / "store" / "curves", format="parquet").to_table()
    assert curves.num_rows == 4 * 2  # two logged steps per run
    status = _sweep(tmp_path, "status", "3")  # a third seed planned, not run
    assert status["matrix"]["seed"] == {"0": {"done": 2, "total": 2}, "1": {"done": 2, "total": 2}, "2": {"done": 0, "total": 2}}
    assert status["matrix"]["decomposition"]["mix"] == {"done": 2, "total": 3}
    assert _sweep(tmp_path, "plan", "1")["stale"] == 2  # the second seed's runs are no longer in the spec


def test_a_failed_run_is_stored_with_its_traceback(tmp_path, monkeypatch):
    spec = tmp_path / "bad.yaml"
    spec.write_text("name: bad\nfixed: {task: 2ant, dataset: omiga/mamujoco/2ant/Expert, num_updates: 5}\n")
    env = {"RECIPE_DATA_DIR": str(tmp_path / "empty-cache")}
    proc = subprocess.run(
        [*_recipe(), "sweep", "run", str(spec), "--results", str(tmp_path / "store"), "--no-progress"],
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, **env},
        check=True,
    )
    assert json.loads(proc.stdout.strip().splitlines()[-1])["failed"] == 1
    (row,) = ds.dataset(tmp_path / "store" / "runs", format="parquet").to_table().to_pylist()
    assert row["status"] == "failed" and "FileNotFoundError" in row["error"] and "recipe data download" in row["error"]


def test_a_packed_sweep_writes_one_row_per_run_equal_to_the_runs_trained_alone(tmp_path):
    """`pack: 2` trains a seed pair as one task; the store holds the same runs with the same numbers."""
    spec = tmp_path / "packed.yaml"
    for pack in (1, 2):
        spec.write_text(SPEC.replace("{seeds}", "2").replace("name: tiny", f"name: tiny\npack: {pack}"))
        subprocess.run(
            [*_recipe(), "sweep", "run", str(spec), "--results", str(tmp_path / f"pack{pack}"), "--no-progress", "--executor", "serial"],
            capture_output=True,
            text=True,
            timeout=600,
            check=True,
        )
    alone, packed = (ds.dataset(tmp_path / f"pack{p}" / "runs").to_table().to_pandas().set_index("run_id").sort_index() for p in (1, 2))
    assert list(alone.index) == list(packed.index) and len(alone) == 4
    assert (packed["status"] == "ok").all()
    for column in ("best_eval_return_mean", "eval_return_mean", "q_tot_2_11"):
        assert np.allclose(alone[column], packed[column], atol=1e-3), column
