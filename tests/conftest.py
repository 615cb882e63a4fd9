"""Small specs and random datasets shared by the tests."""

from __future__ import annotations

import os
import tempfile

import numpy as np
import pytest

from recipe.config import RunConfig
from recipe.data.offline import OfflineData
from recipe.envs.base import EnvSpec, MultiAgentEnv, TimeStep

# The suite's cached plans (sweeps/run_table.py) apart from the user's; its subprocesses inherit it
os.environ["RECIPE_PLAN_CACHE"] = tempfile.mkdtemp(prefix="recipe-plans-")

# Three agents whose observations differ in size, continuous and discrete.
CONTINUOUS = EnvSpec(n_agents=3, obs_dims=(4, 5, 3), state_dim=6, action_dim=2, discrete=False, episode_limit=10)
DISCRETE = EnvSpec(n_agents=2, obs_dims=(5, 4), state_dim=7, action_dim=4, discrete=True, episode_limit=10)


def random_data(spec: EnvSpec, steps: int = 200, seed: int = 0) -> OfflineData:
    rng = np.random.default_rng(seed)
    n, o, a = spec.n_agents, spec.obs_dim, spec.action_dim
    obs = rng.standard_normal((steps, n, o)).astype(np.float32)
    for i, d in enumerate(spec.obs_dims):
        obs[:, i, d:] = 0.0  # padding of the smaller agents
    if spec.discrete:
        legal = rng.random((steps, n, a)) < 0.6
        legal[..., 0] = True  # at least one legal action
        choice = np.array([[rng.choice(np.flatnonzero(legal[t, i])) for i in range(n)] for t in range(steps)])
        actions = np.eye(a, dtype=np.float32)[choice]
    else:
        legal = np.ones((steps, n, a), bool)
        actions = rng.uniform(-1, 1, (steps, n, a)).astype(np.float32)
    terminated = np.zeros(steps, bool)
    terminated[9::10] = True
    return OfflineData.from_steps(
        {
            "obs": obs,
            "state": rng.standard_normal((steps, spec.state_dim)).astype(np.float32),
            "actions": actions,
            "legal": legal,
            "rewards": rng.standard_normal((steps, n)).astype(np.float32),
            "terminated": terminated,
            "truncated": np.zeros(steps, bool),
        }
    )


def without_timings(rows: list[dict]) -> list[dict]:
    """A run's rows without what is measured rather than computed (they differ between repeats)."""
    from recipe.run import TIMING_KEYS

    return [{k: v for k, v in r.items() if k not in TIMING_KEYS} for r in rows]


def tiny_config(**overrides) -> RunConfig:
    base = dict(
        task="two_step_game",
        hidden_dim=16,
        hidden_layers=2,
        mixer_embed_dim=8,
        hypernet_hidden_dim=16,
        batch_sequences=4,
        sequence_length=5,
        device="cpu",
    )
    return RunConfig(**{**base, **overrides})


@pytest.fixture(params=[CONTINUOUS, DISCRETE], ids=["continuous", "discrete"])
def spec(request) -> EnvSpec:
    return request.param


def check_timestep(ts: TimeStep, env: MultiAgentEnv) -> None:
    """A continuous-control TimeStep exactly as the env's spec declares it."""
    spec = env.spec
    assert ts.obs.shape == (spec.n_agents, spec.obs_dim) and ts.obs.dtype == np.float32
    assert ts.state.shape == (spec.state_dim,) and ts.state.dtype == np.float32
    assert ts.legal.shape == (spec.n_agents, spec.action_dim) and ts.legal.dtype == np.bool_ and ts.legal.all()
    assert ts.rewards.shape == (spec.n_agents,) and ts.rewards.dtype == np.float32
    assert np.isfinite(ts.obs).all() and np.isfinite(ts.state).all() and np.isfinite(ts.rewards).all()
    assert isinstance(ts.terminated, bool) and isinstance(ts.truncated, bool)
    for i, d in enumerate(spec.obs_dims):
        assert (ts.obs[i, d:] == 0).all(), f"agent {i}: padding beyond its {d} observations is not zero"
