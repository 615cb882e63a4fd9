"""The serial executor and the Parquet results store: every run committed once, a second run of a
finished spec runs nothing, an extended spec runs only its new cells, failures keep their
traceback, a packed sweep stores what solo runs would. (Ray and the kill -9 tests: test_ray.py.)"""

import json
import os
import subprocess

import numpy as np
import pandas as pd
import pyarrow.dataset as ds
import pytest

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
    assert _sweep(tmp_path, "plan", "1")["not_in_spec"] == 2  # the second seed's runs are no longer in the spec


def test_a_failed_run_is_stored_with_its_error_exits_3_and_retry_failed_reruns_it_once_fixed(tmp_path):
    """A missing dataset fails the run: stored with the error's line, listed, exit status 3, and a
    plain resume leaves it alone. Restore the dataset and `--retry-failed` trains it; the store
    then reads its new row."""
    from recipe.data.vault import write_vault
    from recipe.envs.omiga import OmigaMuJoCo
    from tests.test_paper_layouts import _episodes, omiga_leaves

    spec = tmp_path / "bad.yaml"
    settings = "task: 2ant, dataset: omiga/mamujoco/2ant/Expert, num_updates: 5, hidden_dim: 16, hidden_layers: 1, eval_episodes: 1"
    spec.write_text(f"name: bad\nfixed: {{{settings}}}\n")
    cache = tmp_path / "cache"
    env = {**os.environ, "RECIPE_DATA_DIR": str(cache)}
    cmd = [*_recipe(), "sweep", "run", str(spec), "--results", str(tmp_path / "store"), "--no-progress", "--executor", "serial"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 3, proc.stderr
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    assert summary["failed"] == 1 and summary["failures"][0]["status"] == "failed"
    assert "is not in the cache; run `recipe data download omiga/mamujoco/2ant`" in summary["failures"][0]["error"]
    assert "--retry-failed" in proc.stderr and "Traceback" not in proc.stderr
    (row,) = ds.dataset(tmp_path / "store" / "runs", format="parquet").to_table().to_pylist()
    assert row["status"] == "failed" and "FileNotFoundError" in row["error"]

    again = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env)  # not fixed, not asked: not retried
    assert again.returncode == 3 and json.loads(again.stdout.strip().splitlines()[-1])["ran"] == 0

    episodes = _episodes(OmigaMuJoCo("2ant"), 1, 0.1, seed=3)
    write_vault(cache / "og-marl/omiga/mamujoco/2ant.vlt/Expert", omiga_leaves(episodes))
    fixed = subprocess.run([*cmd, "--retry-failed"], capture_output=True, text=True, timeout=300, env=env)
    assert fixed.returncode == 0, fixed.stderr
    summary = json.loads(fixed.stdout.strip().splitlines()[-1])
    assert summary["ran"] == 1 and summary["ok"] == 1 and summary["failed"] == 0 and summary["done"] == 1
    status = subprocess.run(
        [*_recipe(), "sweep", "status", str(spec), "--results", str(tmp_path / "store"), "--json"], capture_output=True, text=True, env=env
    )
    assert json.loads(status.stdout.strip().splitlines()[-1])["failures"] == []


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
    assert (alone["pack_size"] == 1).all() and (packed["pack_size"] == 2).all()  # seconds: each run's share of its pack's wall
    for column in ("best_eval_return_mean", "eval_return_mean", "q_tot_2_11"):
        assert np.allclose(alone[column], packed[column], atol=1e-3), column


@pytest.mark.slow  # four sweeps: ~20 s on 2 shared cores
def test_a_runs_part_damaged_or_deleted_after_its_commit_is_trained_again(tmp_path):
    """Its runs' claims still say done (issue 41, fault 1): before, `sweep run` counted them as run
    elsewhere and trained nothing, forever. Now the store is asked, and what it lost is trained again."""
    assert _sweep(tmp_path, "run", "2")["done"] == 4  # 4 runs: fresh files, compacted into one part at the end
    runs = tmp_path / "store" / "runs"
    (part,) = [p for p in runs.iterdir() if p.name.startswith("part-")]
    part.write_bytes(part.read_bytes()[:100])  # cut short: unreadable
    again = _sweep(tmp_path, "run", "2")
    assert (again["ran"], again["ok"], again["done"], again["missing"]) == (4, 4, 4, 0)
    table = ds.dataset(runs, format="parquet").to_table()  # plain pyarrow reads the folder again: the bad part is quarantined
    assert table.num_rows == 4 == len(set(table.column("run_id").to_pylist()))
    assert (tmp_path / "store" / "quarantine" / "runs" / part.name).exists()
    for p in [p for p in runs.iterdir() if p.name.startswith("part-")]:
        p.unlink()  # deleted outright
    assert _sweep(tmp_path, "run", "2")["ran"] == 4
    assert _sweep(tmp_path, "run", "2")["ran"] == 0  # and a finished store runs nothing


def test_a_one_run_retry_leaves_raw_pandas_one_row_per_run(tmp_path):
    """Fault 10 of issue 41: a failed run compacted into a part, then retried alone, left its stale
    row beside the new one (a single fresh file was never compacted): pandas read both."""
    from recipe.data.vault import write_vault
    from recipe.envs.omiga import OmigaMuJoCo
    from tests.test_paper_layouts import _episodes, omiga_leaves

    spec = tmp_path / "half.yaml"
    small = "num_updates: 5, hidden_dim: 16, hidden_layers: 1, eval_episodes: 1"
    spec.write_text(
        f"name: half\nfixed: {{{small}}}\nzip:\n  - - {{task: two_step_game, dataset: uniform}}\n"
        "    - {task: 2ant, dataset: omiga/mamujoco/2ant/Expert}\n"
    )
    cache, store = tmp_path / "cache", tmp_path / "store"
    env = {**os.environ, "RECIPE_DATA_DIR": str(cache)}
    cmd = [*_recipe(), "sweep", "run", str(spec), "--results", str(store), "--no-progress", "--executor", "serial"]
    assert subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env).returncode == 3  # the 2ant run fails
    assert [f.name.startswith("part-") for f in (store / "runs").glob("*.parquet")] == [True]  # both rows in one part
    write_vault(cache / "og-marl/omiga/mamujoco/2ant.vlt/Expert", omiga_leaves(_episodes(OmigaMuJoCo("2ant"), 1, 0.1, seed=3)))
    fixed = subprocess.run([*cmd, "--retry-failed"], capture_output=True, text=True, timeout=300, env=env)
    assert fixed.returncode == 0, fixed.stderr
    raw = pd.read_parquet(store / "runs")
    assert len(raw) == 2 == raw["run_id"].nunique() and set(raw["status"]) == {"ok"}
