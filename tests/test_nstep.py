"""Value targets over n steps as one option (issue 27): OfflineData.over_steps gives each sampleable
transition up to n steps of its episode, and a 3-step TD from tests/options_plugin.py (its
`prepare` and `target`, nothing else) trains, sweeps over its n and reports. With n = 1 it is TD,
bit for bit."""

import numpy as np
import pandas as pd
import pytest
import torch

from recipe.data.offline import OfflineData
from tests.test_option_params import _last_json, _recipe_run


def _episodes() -> OfflineData:
    """Rewards 1..7: an episode that terminates at step 3, then one truncated at step 6."""
    t = 7
    return OfflineData.from_steps(
        {
            "obs": np.arange(t, dtype=np.float32).reshape(t, 1, 1),
            "state": np.zeros((t, 1), np.float32),
            "actions": np.zeros((t, 1, 1), np.float32),
            "legal": np.ones((t, 1, 1), bool),
            "rewards": np.arange(1, t + 1, dtype=np.float32).reshape(t, 1),
            "terminated": np.array([0, 0, 0, 1, 0, 0, 0], bool),
            "truncated": np.array([0, 0, 0, 0, 0, 0, 1], bool),
        }
    )


def test_over_steps_by_hand():
    data = _episodes()
    three = data.over_steps(3, discount=0.5)
    rows = three.sample_positions  # steps 0-5 (6 is a truncated end: no next observation)
    assert rows.tolist() == [0, 1, 2, 3, 4, 5]
    assert three.rewards[rows, 0].tolist() == [1 + 0.5 * 2 + 0.25 * 3, 2 + 0.5 * 3 + 0.25 * 4, 3 + 0.5 * 4, 4, 5 + 0.5 * 6, 6]
    assert three.horizon[rows].tolist() == [3, 3, 2, 1, 2, 1]  # stops at the termination, and before the truncated end
    assert three.terminated[rows].tolist() == [0, 1, 1, 1, 0, 0]
    assert three.next_index[rows].tolist() == [3, 3, 3, 3, 6, 6]
    one = data.over_steps(1, discount=0.5)
    for name in ("rewards", "terminated", "next_index"):
        assert torch.equal(getattr(one, name), getattr(data, name))
    batch = three.sample(2, 3, torch.Generator().manual_seed(0))
    assert batch.steps.shape == (6,) and set(data.sample(2, 3, torch.Generator()).steps.tolist()) == {1.0}


def _rows(path) -> pd.DataFrame:
    rows = pd.read_parquet(path)
    return rows.drop(columns=[c for c in rows if c in ("run_id", "updates_per_second", "eval_seconds")])


@pytest.mark.slow  # subprocesses and a sweep: ~30 s on the AVX2 kind
def test_n_step_td_is_td_at_one_step_and_sweeps_and_reports(tmp_path):
    common = ["num_updates=60", "log_every=20", "eval_every=60"]
    _recipe_run("train", "value_learning=td_nstep", "n_steps=1", *common, "--out", str(tmp_path / "n1.parquet"))
    _recipe_run("train", "value_learning=td", *common, "--out", str(tmp_path / "td.parquet"))
    pd.testing.assert_frame_equal(_rows(tmp_path / "n1.parquet"), _rows(tmp_path / "td.parquet"))  # bit for bit
    refused = _recipe_run("train", "value_learning=td_nstep", "mode=online", check=False)
    assert refused.returncode == 2 and "mode=offline only" in refused.stderr

    spec, store = tmp_path / "nstep.yaml", tmp_path / "store"
    spec.write_text(
        "name: nstep\nfixed: {task: two_step_game, num_updates: 200, log_every: 100, eval_every: 100, hidden_dim: 16}\n"
        "grid: {decomposition: [mix, vdn], value_learning: [td_nstep], n_steps: [1, 3]}\nseeds: 2\n"
    )
    done = _last_json(_recipe_run("sweep", "run", str(spec), "--results", str(store), "--executor", "serial", "--no-progress"))
    assert done["done"] == 8
    assert sorted(pd.read_parquet(store / "runs")["n_steps"].unique()) == [1, 3]
    report = _last_json(_recipe_run("report", str(store), "--spec", str(spec), "--out", str(tmp_path / "report")))
    assert "main" in report["rendered"] and "learning_curves" in report["rendered"], report


@pytest.mark.parametrize("n", [2, 3])
def test_a_longer_target_sees_rewards_further_on(n):
    data = _episodes().over_steps(n, discount=0.9)
    assert (data.horizon[data.sample_positions] <= n).all() and data.horizon[0] == n
