"""The MA-MuJoCo adapter on the real environments: specs, whole random episodes, padding,
terminated vs truncated, seeding, action rescaling and refused names."""

from __future__ import annotations

import gymnasium_robotics  # noqa: E402,F401  (a core dependency: a missing install must fail, not skip)
import numpy as np
import pytest

from recipe.envs.mamujoco import PAPER_TASKS, MaMuJoCo  # noqa: E402
from tests.conftest import check_timestep  # noqa: E402

# name -> (scenario, agent_conf, n_agents, obs_dims, state_dim, action_dim)
EXPECTED = {
    "2ant": ("Ant", "2x4", 2, (63, 63), 105, 4),
    "3hopper": ("Hopper", "3x1", 3, (8, 9, 8), 11, 1),
    "6halfcheetah": ("HalfCheetah", "6x1", 6, (9, 9, 8, 9, 9, 8), 17, 1),
    "walker2d_2x3": ("Walker2d", "2x3", 2, (12, 12), 17, 3),  # a user-named task
}


@pytest.fixture(autouse=True)
def _tmp_cwd(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo may write MUJOCO_LOG.TXT into the working directory


def make(name: str) -> MaMuJoCo:
    scenario, agent_conf = EXPECTED[name][:2]
    return MaMuJoCo(scenario, agent_conf)


def record_steps(env: MaMuJoCo, monkeypatch) -> list:
    """Wrap the real env's step to keep what went in and what came out."""
    calls, original = [], env.env.step

    def step(actions):
        out = original(actions)
        calls.append(
            {
                "actions": {k: np.array(v) for k, v in actions.items()},
                "out": out,
                "agents_after": list(env.env.agents),
                "state": np.array(env.env.state()),
            }
        )
        return out

    monkeypatch.setattr(env.env, "step", step)
    return calls


@pytest.mark.parametrize("name", list(EXPECTED))
def test_spec(name):
    scenario, agent_conf, n, obs_dims, state_dim, action_dim = EXPECTED[name]
    env = make(name)
    try:
        s = env.spec
        assert (s.n_agents, s.obs_dims, s.state_dim, s.action_dim, s.discrete, s.episode_limit) == (
            n,
            obs_dims,
            state_dim,
            action_dim,
            False,
            1000,
        )
        assert env.agents == list(env.env.possible_agents) == [f"agent_{i}" for i in range(n)]
    finally:
        env.close()


def test_paper_tasks():
    assert PAPER_TASKS == {"2ant": ("Ant", "2x4"), "3hopper": ("Hopper", "3x1"), "6halfcheetah": ("HalfCheetah", "6x1")}
    for name, (scenario, agent_conf) in PAPER_TASKS.items():
        assert EXPECTED[name][:2] == (scenario, agent_conf)


@pytest.mark.parametrize("name", list(EXPECTED))
def test_random_episode(name, monkeypatch):
    env = make(name)
    calls = record_steps(env, monkeypatch)
    rng = np.random.default_rng(0)
    ts = env.reset(seed=0)
    check_timestep(ts, env)
    assert (ts.rewards == 0).all() and not ts.last
    steps = 0
    while not ts.last:
        ts = env.step(rng.uniform(-1, 1, (env.spec.n_agents, env.spec.action_dim)).astype(np.float32))
        steps += 1
        check_timestep(ts, env)
        obs, rewards, terms, truncs, _ = calls[-1]["out"]
        # exactly what the env reported, in possible_agents order
        assert ts.terminated == any(terms.values()) and ts.truncated == any(truncs.values())
        np.testing.assert_array_equal(ts.rewards, np.array([rewards[a] for a in env.agents], np.float32))
        assert len(set(ts.rewards.tolist())) == 1  # one shared reward, repeated per agent
        for i, a in enumerate(env.agents):
            np.testing.assert_array_equal(ts.obs[i, : env.spec.obs_dims[i]], np.asarray(obs[a], np.float32))
        np.testing.assert_array_equal(ts.state, calls[-1]["state"].astype(np.float32))
        assert steps <= env.spec.episode_limit
    # After the terminal step the env has no agents left, yet the final observations are all there.
    assert calls[-1]["agents_after"] == []
    assert (np.abs(ts.obs).sum(axis=1) > 0).all()
    assert ts.truncated == (steps == env.spec.episode_limit)
    if name == "6halfcheetah":  # HalfCheetah never falls over: only the time limit ends it
        assert steps == 1000 and ts.truncated and not ts.terminated
    if name in ("3hopper", "walker2d_2x3"):  # random hoppers and walkers fall over early
        assert steps < 1000 and ts.terminated and not ts.truncated
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros((env.spec.n_agents, env.spec.action_dim), np.float32))
    env.close()


def test_step_before_reset_is_refused():
    env = make("3hopper")
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros((3, 1), np.float32))
    env.close()


@pytest.mark.parametrize("name", ["2ant", "3hopper"])
def test_seeded_reset(name):
    env, other = make(name), make(name)
    rng = np.random.default_rng(1)
    actions = rng.uniform(-1, 1, (5, env.spec.n_agents, env.spec.action_dim)).astype(np.float32)
    a, b = env.reset(seed=7), other.reset(seed=7)
    np.testing.assert_array_equal(a.obs, b.obs)
    np.testing.assert_array_equal(a.state, b.state)
    for u in actions:
        a, b = env.step(u), other.step(u)
        np.testing.assert_array_equal(a.obs, b.obs)
        np.testing.assert_array_equal(a.rewards, b.rewards)
    again = env.reset(seed=7)
    np.testing.assert_array_equal(again.obs, other.reset(seed=7).obs)
    assert not np.array_equal(env.reset(seed=8).obs, again.obs)
    env.close()
    other.close()


@pytest.mark.parametrize("scenario,agent_conf", [("Ant", "2x4"), ("Humanoid", "9|8")])
def test_actions_map_to_box_bounds(scenario, agent_conf, monkeypatch):
    env = MaMuJoCo(scenario, agent_conf)
    n, dim = env.spec.n_agents, env.spec.action_dim
    calls = record_steps(env, monkeypatch)
    env.reset(seed=0)
    for value, bound in ((-1.0, "low"), (1.0, "high")):
        env.step(np.full((n, dim), value, np.float32))
        sent = calls[-1]["actions"]
        for a in env.agents:
            space = env.env.action_space(a)
            assert sent[a].shape == space.shape and sent[a].dtype == space.dtype
            np.testing.assert_allclose(sent[a], getattr(space, bound), rtol=0, atol=1e-7)
            assert space.contains(sent[a])
    mid = env.env_actions(np.zeros((n, dim)))
    for a in env.agents:
        space = env.env.action_space(a)
        np.testing.assert_allclose(mid[a], (space.low + space.high) / 2, atol=1e-7)
    # outside [-1, 1] is clipped to the bounds; the wrong shape is refused
    over = env.env_actions(np.full((n, dim), 3.0))
    for a in env.agents:
        np.testing.assert_allclose(over[a], env.env.action_space(a).high)
    with pytest.raises(ValueError, match="shape"):
        env.env_actions(np.zeros((n, dim + 1)))
    env.close()


def test_humanoid_bounds_are_not_unit():
    env = MaMuJoCo("Humanoid", "9|8")
    assert env.action_dims == (9, 8) and env.spec.action_dim == 9  # agent 1 ignores its 9th dimension
    high = env.env.action_space("agent_0").high
    assert np.allclose(high, 0.4)
    env.close()


def test_halfcheetah_construction_writes_no_log(tmp_path):
    MaMuJoCo("HalfCheetah", "6x1").close()  # its model raises a MuJoCo deprecation warning when compiled
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


@pytest.mark.parametrize(
    "scenario,agent_conf,bad",
    [
        ("Antt", "2x4", "'Antt'"),
        ("Ant", "3x7", "'3x7'"),
        ("Hopper", "2x4", "'2x4'"),
        ("Ant", "", "''"),
        ("", "2x4", "''"),
    ],
)
def test_bad_names_are_refused(scenario, agent_conf, bad):
    with pytest.raises(ValueError, match=bad):
        MaMuJoCo(scenario, agent_conf)


def test_bad_agent_obsk_is_refused():
    with pytest.raises(ValueError, match="agent_obsk"):
        MaMuJoCo("Hopper", "3x1", agent_obsk=-1)
