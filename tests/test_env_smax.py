"""The SMAX adapter: one random-legal episode per map, shapes, masks, episode ends, seeding."""

from __future__ import annotations

import numpy as np
import pytest

from recipe.envs.base import TimeStep
from recipe.envs.smax import MAPS, SMAX

pytestmark = [pytest.mark.smax]
pytest.importorskip("jaxmarl")

EXPECTED = {  # map -> (agents, obs_dim, state_dim, action_dim, ally unit type ids allowed)
    "3m": (3, 75, 72, 8, {0}),
    "2s3z": (5, 127, 120, 10, {2, 3}),
    "terran_5_vs_5": (5, 127, 120, 10, {0, 1}),
    "zerg_5_vs_5": (5, 127, 120, 10, {4, 5}),
}


@pytest.fixture(scope="module", params=list(MAPS))
def env(request) -> SMAX:
    return SMAX(request.param)


@pytest.fixture(scope="module")
def episode(env) -> list[TimeStep]:
    """One random-legal episode from reset to its end: [first, ..., last]."""
    rng = np.random.default_rng(0)
    steps = [env.reset(seed=123)]
    while not steps[-1].last and len(steps) <= env.spec.episode_limit + 1:
        actions = np.array([rng.choice(np.flatnonzero(row)) for row in steps[-1].legal])
        steps.append(env.step(actions))
    return steps


def random_legal(ts: TimeStep, rng) -> np.ndarray:
    return np.array([rng.choice(np.flatnonzero(row)) for row in ts.legal])


def test_spec(env):
    n, o, s, a, _ = EXPECTED[env.map_name]
    spec = env.spec
    assert (spec.n_agents, spec.obs_dims, spec.state_dim, spec.action_dim) == (n, (o,) * n, s, a)
    assert spec.discrete and spec.episode_limit == 100


def test_shapes_dtypes_and_masks_every_step(env, episode):
    spec = env.spec
    for ts in episode:
        assert ts.obs.shape == (spec.n_agents, spec.obs_dim) and ts.obs.dtype == np.float32
        assert ts.state.shape == (spec.state_dim,) and ts.state.dtype == np.float32
        assert ts.legal.shape == (spec.n_agents, spec.action_dim) and ts.legal.dtype == np.bool_
        assert ts.rewards.shape == (spec.n_agents,) and ts.rewards.dtype == np.float32
        assert ts.legal.any(axis=1).all(), "every agent needs a legal action"
        assert np.isfinite(ts.obs).all() and np.isfinite(ts.state).all() and np.isfinite(ts.rewards).all()


def test_episode_end(env, episode):
    *middle, last = episode
    assert last.last and not any(ts.last for ts in middle)
    assert not (last.terminated and last.truncated)
    n_steps = len(episode) - 1
    assert 1 <= n_steps <= env.spec.episode_limit
    if last.truncated:
        assert n_steps == env.spec.episode_limit
    # The final observation/state belong to the ended episode, not an auto-reset one:
    # in a won/lost battle one whole team has zeroed (dead) features in the world state.
    n = env.spec.n_agents  # allies; the enemy team has as many units on these maps
    units = last.state[: 2 * n * 10].reshape(2 * n, 10)  # 10 = health, x, y, cooldown, 6 type bits
    team_dead = [not units[:n].any(), not units[n:].any()]
    assert any(team_dead) == last.terminated
    if env.info["battle_won"]:
        assert team_dead[1] and not team_dead[0] and last.rewards[0] >= 1.0
    with pytest.raises(RuntimeError):
        env.step(np.zeros(n, dtype=int))


def test_unit_types(env, episode):
    # the map's unit types (world state ends with the raw type id of every unit); enemies mirror allies
    n, allowed = env.spec.n_agents, EXPECTED[env.map_name][4]
    types = episode[0].state[-2 * n :].astype(int)
    assert set(types[:n]) <= allowed and np.array_equal(types[:n], types[n:])


def test_seeded_reset(env):
    rng = np.random.default_rng(1)
    a, b, c = env.reset(seed=5), env.reset(seed=5), env.reset(seed=6)
    np.testing.assert_array_equal(a.obs, b.obs)
    np.testing.assert_array_equal(a.state, b.state)
    assert not np.array_equal(a.state, c.state)
    # same seed and same actions -> same trajectory
    runs = []
    for _ in range(2):
        ts, traj, rng = env.reset(seed=5), [], np.random.default_rng(1)
        for _ in range(5):
            ts = env.step(random_legal(ts, rng))
            traj.append(np.concatenate([ts.state, ts.rewards]))
        runs.append(np.stack(traj))
    np.testing.assert_array_equal(runs[0], runs[1])


def test_illegal_action_raises(env):
    ts = env.reset(seed=0)
    legal_actions = np.array([np.flatnonzero(row)[0] for row in ts.legal])
    agent = 1
    illegal = np.flatnonzero(~ts.legal[agent])
    bad_action = int(illegal[0]) if illegal.size else env.spec.action_dim
    bad = legal_actions.copy()
    bad[agent] = bad_action
    with pytest.raises(ValueError, match=rf"illegal action {bad_action}\b.*agent {agent}"):
        env.step(bad)
    out_of_range = legal_actions.copy()
    out_of_range[0] = env.spec.action_dim
    with pytest.raises(ValueError, match="agent 0"):
        env.step(out_of_range)
    env.step(legal_actions)  # a rejected step changes nothing: the episode goes on


def test_unknown_map():
    with pytest.raises(ValueError, match="3m"):
        SMAX("8m_vs_9m")


def test_truncated_at_episode_limit():
    env = SMAX("3m", episode_limit=4)  # too short for a battle to end: the teams start ~16 apart
    assert env.spec.episode_limit == 4
    rng = np.random.default_rng(0)
    first = ts = env.reset(seed=3)
    for _ in range(4):
        assert not ts.last
        ts = env.step(random_legal(ts, rng))
    assert ts.truncated and not ts.terminated
    assert not np.array_equal(ts.state, first.state)  # the episode's own final state, not a reset one
    with pytest.raises(RuntimeError):
        env.step(random_legal(ts, rng))


def test_missing_jaxmarl_message(monkeypatch):
    monkeypatch.setitem(__import__("sys").modules, "jaxmarl", None)  # as if not installed
    with pytest.raises(ImportError, match=r"pip install -e '\.\[smax\]'"):
        SMAX("3m")


def test_online_training_on_smax_acts_only_legally():
    """The trainer end to end on a real SMAX map: exploration and evaluation go through the legal
    masks (the adapter raises on an illegal action, which would end the run as failed)."""
    from recipe.config import RunConfig
    from recipe.train import train

    cfg = RunConfig(
        task="3m",
        mode="online",
        decomposition="mix",
        hidden_dim=16,
        hidden_layers=1,
        batch_sequences=4,
        sequence_length=4,
        num_updates=40,
        learning_starts=40,
        log_every=20,
        eval_every=40,
        eval_episodes=2,
        exploration_noise=0.5,
        device="cpu",
    )
    result = train(cfg)
    assert result.status == "ok", result.error
    assert result.summary()["eval_return_mean"] is not None


def test_scripted_controller_is_legal_and_beats_random_play():
    import numpy as np

    from recipe.envs.smax import SMAX
    from recipe.evaluate import random_legal_actions

    env = SMAX("3m")
    rng = np.random.default_rng(0)

    def mean_return(scripted: bool) -> float:
        returns = []
        for episode in range(6):
            ts, total = env.reset(seed=episode), 0.0
            while not ts.last:
                actions = env.scripted_actions() if scripted else random_legal_actions(ts.legal, True, rng)
                assert ts.legal[np.arange(3), actions].all()
                ts = env.step(actions)
                total += float(ts.rewards.mean())
            returns.append(total)
        return float(np.mean(returns))

    assert mean_return(True) > mean_return(False) + 0.3
