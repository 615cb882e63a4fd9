"""`recipe train` on every task in every mode: offline from a built tier (built on first use),
online, and offline-to-online. Slow (it builds datasets); SMAX maps run in the smax group."""

import json
import subprocess

import pytest

from tests.test_train import _recipe

CONTROL = ["two_step_game", "2ant", "3hopper", "6halfcheetah", "simple_spread", "simple_spread_discrete"]
SMAX_MAPS = ["3m", "2s3z", "terran_5_vs_5", "zerg_5_vs_5"]
MODES = ["offline", "online", "offline_to_online"]
TINY = [
    "hidden_dim=16",
    "hidden_layers=1",
    "batch_sequences=4",
    "sequence_length=4",
    "num_updates=20",
    "online_updates=20",
    "learning_starts=30",
    "log_every=10",
    "eval_every=20",
    "eval_episodes=1",
    "device=cpu",
    "dataset_size=3000",  # a prefix of the built tier (the full ones hold ~1M transitions)
]


def _train(task: str, mode: str, tmp_path) -> dict:
    dataset = {"two_step_game": "uniform"}.get(task, "good" if task in SMAX_MAPS else "expert")
    proc = subprocess.run(
        [*_recipe(), "train", f"task={task}", f"mode={mode}", f"dataset={dataset}", *TINY, "--json", "--no-progress"],
        capture_output=True,
        text=True,
        timeout=900,
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _check(summary: dict, task: str, mode: str) -> None:
    assert summary["status"] == "ok", summary.get("error")
    assert summary["steps"] == (40 if mode == "offline_to_online" else 20)
    assert summary["eval_return_mean"] is not None
    if task != "two_step_game" and mode != "online":  # built tiers score against their own reference
        assert summary["eval_normalized_mean"] is not None


@pytest.mark.slow
@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("task", CONTROL)
def test_every_task_in_every_mode(task, mode, tmp_path):
    _check(_train(task, mode, tmp_path), task, mode)


@pytest.mark.smax
@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("task", SMAX_MAPS)
def test_every_smax_map_in_every_mode(task, mode, tmp_path):
    _check(_train(task, mode, tmp_path), task, mode)
