"""The training loop end to end on the real two-step game: reproducibility, divergence as a
result, the command line's JSON and Parquet output, and the sampler."""

import json
import shutil
import subprocess
import sys

import numpy as np
import pyarrow.parquet as pq
import torch

from recipe.config import RunConfig
from recipe.data.offline import OfflineData
from recipe.run import TIMING_KEYS
from recipe.train import train


def _quick(**overrides) -> RunConfig:
    return RunConfig(**{"task": "two_step_game", "num_updates": 60, "log_every": 20, "eval_every": 30, "device": "cpu", **overrides})


def test_a_run_is_determined_by_its_config_and_seed():
    def rows(seed):
        return [{k: v for k, v in r.items() if k not in TIMING_KEYS} for r in train(_quick(seed=seed)).rows]

    assert rows(3) == rows(3)
    assert rows(3) != rows(4)


def test_rows_have_the_diagnostics_and_evaluations():
    result = train(_quick(decomposition="mix", extraction="awr", value_learning="iql"))
    assert result.status == "ok"
    assert [r["step"] for r in result.rows] == [20, 30, 40, 60]
    for key in (
        "td_loss_raw",
        "td_loss_norm",
        "q_tot_mean",
        "q_tot_abs_max",
        "actor_loss",
        "grad_norm",
        "svn_scale",
        "awr_weight_mean",
        "awr_weight_max",
        "v_loss",
        "updates_per_second",
    ):
        assert all(key in r for r in result.rows), key
    assert [r["step"] for r in result.rows if "eval_return_mean" in r] == [30, 60]
    assert result.provenance["dataset_checksum"] and result.provenance["version_torch"]


def test_divergence_ends_the_run_as_a_result_and_keeps_its_rows():
    result = train(_quick(divergence_bound=0.5, num_updates=400))
    assert result.status == "diverged"
    assert result.rows and result.rows[-1]["q_tot_abs_max"] > 0.5
    assert result.summary()["steps"] < 400


def test_sampler_follows_episode_boundaries():
    # Two episodes: 3 steps ending in termination, then 2 steps ending in truncation.
    steps = 5
    data = OfflineData.from_steps(
        {
            "obs": np.arange(steps, dtype=np.float32).reshape(steps, 1, 1),
            "state": np.zeros((steps, 1), np.float32),
            "actions": np.arange(steps, dtype=np.float32).reshape(steps, 1, 1) / 10,  # inside [-1, 1], as actions are
            "legal": np.ones((steps, 1, 1), bool),
            "rewards": np.zeros((steps, 1), np.float32),
            "terminated": np.array([0, 0, 1, 0, 0], bool),
            "truncated": np.array([0, 0, 0, 0, 1], bool),
        }
    )
    assert data.sample_positions.tolist() == [0, 1, 2, 3]  # the truncated last step has no next obs
    batch = data.sample(50, 3, torch.Generator().manual_seed(0))
    o, nxt, done = batch.obs.flatten(), batch.next_obs.flatten(), batch.done
    for a, b, d in zip(o.tolist(), nxt.tolist(), done.tolist(), strict=True):
        assert (a, b, d) in {(0, 1, 0), (1, 2, 0), (2, 2, 1), (3, 4, 0)}
    torch.testing.assert_close(batch.next_actions.flatten(), nxt / 10)


def _recipe() -> list[str]:
    exe = shutil.which("recipe")
    return [exe] if exe else [sys.executable, "-m", "recipe.cli"]


def test_command_line_train_json_and_parquet(tmp_path):
    out = tmp_path / "run.parquet"
    proc = subprocess.run(
        [*_recipe(), "train", "task=two_step_game", "decomposition=mix", "seed=0", "num_updates=100", "--json", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    )
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    for key in ("run_id", "status", "steps", "updates_per_second", "eval_return_mean", "td_loss_raw", "q_tot_mean", "grad_norm"):
        assert key in summary, key
    assert summary["run_id"] == RunConfig(task="two_step_game", decomposition="mix", seed=0, num_updates=100).run_id()
    assert summary["status"] == "ok" and summary["steps"] == 100
    assert all(isinstance(summary[f"q_tot_{s}_{a}{b}"], float) for s in range(3) for a in (0, 1) for b in (0, 1))
    table = pq.read_table(out)
    assert table.num_rows == 1 and table.column("run_id")[0].as_py() == summary["run_id"]
    assert table.column("eval_return_mean")[0].as_py() == summary["eval_return_mean"]
    assert json.loads(table.schema.metadata[b"recipe.config"])["decomposition"] == "mix"


def test_command_line_refuses_a_bad_key_with_a_suggestion():
    proc = subprocess.run([*_recipe(), "train", "decompositon=mix"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "did you mean 'decomposition'" in proc.stderr


def test_dataset_with_wrong_shapes_is_refused_naming_the_field():
    import pytest

    from recipe.envs.two_step import uniform_dataset_arrays

    steps = uniform_dataset_arrays()
    bad = {**steps, "rewards": steps["rewards"].mean(-1)}  # a team reward [T] instead of [T, N]
    with pytest.raises(ValueError, match="'rewards' has shape \\(32,\\)"):
        OfflineData.from_steps(bad)
    illegal = {**steps, "legal": np.zeros_like(steps["legal"])}
    with pytest.raises(ValueError, match="not legal"):
        OfflineData.from_steps(illegal)


def test_parquet_keeps_columns_that_only_evaluation_rows_have(tmp_path):

    result = train(_quick())  # rows at 20 (no eval), 30 (eval), 40, 60 (eval)
    table = pq.read_table(result.to_parquet(tmp_path / "r.parquet"))
    assert table.column("step").to_pylist() == [20, 30, 40, 60]
    evals = table.column("eval_return_mean").to_pylist()
    assert evals[0] is None and evals[1] is not None and evals[3] is not None
