"""Online training with the same agent, offline-to-online, and checkpoints that resume exactly."""

import pickle

import numpy as np
import pytest
import torch

from recipe.checkpoints import checkpoint_path
from recipe.config import RunConfig
from recipe.data.replay import ReplayBuffer
from recipe.envs.base import EnvSpec, TimeStep
from recipe.train import train
from tests.conftest import without_timings


@pytest.mark.parametrize("mode", ["offline", "online", "offline_to_online"])
def test_an_interrupted_and_resumed_run_ends_as_one_left_alone(tmp_path, mode):
    cfg = RunConfig(
        task="two_step_game",
        mode=mode,
        num_updates=200,
        online_updates=200,
        device="cpu",
        checkpoint_every=50,
        checkpoint_dir=str(tmp_path),
        log_every=20,
        eval_every=100,
    )
    alone = train(RunConfig(**{**cfg.model_dump(), "checkpoint_dir": ""}))
    first = train(cfg, stop_at=120)
    assert first.status == "interrupted" and checkpoint_path(cfg).exists()
    resumed = train(cfg)
    assert resumed.status == "ok"
    assert without_timings(resumed.rows) == without_timings(alone.rows)
    assert not checkpoint_path(cfg).exists()  # a finished run leaves no checkpoint behind


class _Evil:
    def __reduce__(self):
        return (exec, ("import pathlib; pathlib.Path('PWNED').write_text('x')",))


def test_a_checkpoint_cannot_run_code(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    cfg = RunConfig(task="two_step_game", num_updates=10, device="cpu", checkpoint_dir=str(tmp_path), checkpoint_every=5)
    ckpt = checkpoint_path(cfg)
    with open(ckpt, "wb") as f:
        pickle.dump({"run_id": cfg.run_id(), "payload": _Evil()}, f, protocol=2)
    with pytest.warns(UserWarning, match="cannot be loaded.*UnpicklingError"):  # refused, set aside, the run starts over
        assert train(cfg).status == "ok"
    assert not (tmp_path / "PWNED").exists() and (tmp_path / f"{ckpt.name}.corrupt").is_file()


def test_online_training_beats_the_random_policy():
    # Random joint play of the two-step game earns (7 + 2.5) / 2 = 4.75 on average.
    result = train(RunConfig(task="two_step_game", mode="online", decomposition="mix", num_updates=600, device="cpu"))
    assert result.status == "ok"
    assert result.summary()["eval_return_mean"] > 4.75
    online_rows = [r for r in result.rows if r["phase"] == "online"]
    assert online_rows and online_rows[-1]["env_steps"] == 64 + 600  # learning_starts + one per update
    assert any("train_return_mean" in r for r in online_rows)


def test_offline_to_online_switches_phase_at_num_updates():
    result = train(
        RunConfig(
            task="two_step_game", mode="offline_to_online", num_updates=100, online_updates=100, log_every=50, eval_every=50, device="cpu"
        )
    )
    assert [(r["step"], r["phase"]) for r in result.rows] == [(50, "offline"), (100, "offline"), (150, "online"), (200, "online")]


def test_replay_buffer_links_next_actions_and_bootstraps_truncation():
    spec = EnvSpec(n_agents=1, obs_dims=(1,), state_dim=1, action_dim=2, discrete=True, episode_limit=3)

    def ts(x, terminated=False, truncated=False):
        return TimeStep(
            np.array([[x]], np.float32), np.array([x], np.float32), np.ones((1, 2), bool), np.array([x], np.float32), terminated, truncated
        )

    a0, a1 = np.array([[1.0, 0.0]], np.float32), np.array([[0.0, 1.0]], np.float32)
    buf = ReplayBuffer(spec, capacity=8, device=torch.device("cpu"))
    buf.add(ts(0), a0, ts(1))
    buf.add(ts(1), a1, ts(2, terminated=True))  # terminal: done = 1
    buf.add(ts(3), a1, ts(4, truncated=True))  # time limit: done = 0, next action from the policy
    buf.set_last_next_actions(a0)
    d = buf.data
    assert d["done"][:3].tolist() == [0.0, 1.0, 0.0]
    assert torch.equal(d["next_actions"][0], torch.as_tensor(a1))  # the action actually taken next
    assert torch.equal(d["next_actions"][2], torch.as_tensor(a0))
    assert d["next_obs"][2].item() == 4.0  # the real final observation of the truncated episode
