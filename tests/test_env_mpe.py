"""The MPE simple_spread adapter on the real environment: specs, whole random episodes (a
truncation at 25, never a termination), seeding, the [-1, 1] -> Box(0, 1) map, refused arguments."""

from __future__ import annotations

import mpe2  # noqa: E402,F401  (a core dependency: a missing install must fail, not skip)
import numpy as np
import pytest

from recipe.envs.mpe import SimpleSpread  # noqa: E402
from tests.conftest import check_timestep  # noqa: E402


@pytest.fixture(autouse=True)
def _tmp_cwd(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)


def record_steps(env: SimpleSpread, monkeypatch) -> list:
    """Wrap the real env's step to keep what went in and what came out."""
    calls, original = [], env.env.step

    def step(actions):
        sent = {k: np.array(v) for k, v in actions.items()}
        out = original(actions)
        calls.append({"actions": sent, "out": out, "agents_after": list(env.env.agents), "state": np.array(env.env.state())})
        return out

    monkeypatch.setattr(env.env, "step", step)
    return calls


def random_actions(env: SimpleSpread, rng: np.random.Generator, legal: np.ndarray | None = None) -> np.ndarray:
    n, a = env.spec.n_agents, env.spec.action_dim
    if env.spec.discrete:
        legal = np.ones((n, a), bool) if legal is None else legal
        return np.array([rng.choice(np.flatnonzero(legal[i])) for i in range(n)])
    return rng.uniform(-1, 1, (n, a)).astype(np.float32)


@pytest.mark.parametrize("continuous", [True, False], ids=["continuous", "discrete"])
def test_spec(continuous):
    env = SimpleSpread(continuous=continuous)
    s = env.spec
    assert (s.n_agents, s.obs_dims, s.state_dim, s.action_dim, s.discrete, s.episode_limit) == (3, (18, 18, 18), 54, 5, not continuous, 25)
    assert env.agents == list(env.env.possible_agents) == ["agent_0", "agent_1", "agent_2"]
    space = env.env.action_space("agent_0")
    if continuous:
        assert space.shape == (5,) and (space.low == 0).all() and (space.high == 1).all()
    else:
        assert space.n == 5
    env.close()


def test_other_sizes():
    env = SimpleSpread(n_agents=4, max_cycles=7)
    assert env.spec.n_agents == 4 and env.spec.episode_limit == 7
    assert env.spec.state_dim == sum(env.spec.obs_dims)  # state() is every agent's observation
    ts, steps = env.reset(seed=0), 0
    while not ts.last:
        ts, steps = env.step(random_actions(env, np.random.default_rng(steps))), steps + 1
        check_timestep(ts, env)
    assert steps == 7 and ts.truncated and not ts.terminated
    env.close()


@pytest.mark.parametrize("continuous", [True, False], ids=["continuous", "discrete"])
def test_random_episode(continuous, monkeypatch):
    env = SimpleSpread(continuous=continuous)
    calls = record_steps(env, monkeypatch)
    rng = np.random.default_rng(0)
    ts = env.reset(seed=0)
    check_timestep(ts, env)
    assert (ts.rewards == 0).all() and not ts.last
    for t in range(1, 26):
        ts = env.step(random_actions(env, rng, ts.legal))
        check_timestep(ts, env)
        obs, rewards, terms, truncs, _ = calls[-1]["out"]
        assert not ts.terminated and not any(terms.values())  # simple_spread never terminates
        assert ts.truncated == (t == 25) == any(truncs.values())
        np.testing.assert_array_equal(ts.rewards, np.array([rewards[a] for a in env.agents], np.float32))
        for i, a in enumerate(env.agents):
            np.testing.assert_array_equal(ts.obs[i], obs[a])
        np.testing.assert_array_equal(ts.state, calls[-1]["state"])
        np.testing.assert_array_equal(ts.state, ts.obs.reshape(-1))  # state = the agents' observations
        assert (ts.rewards < 0).all()  # minus distances (and collisions): never positive
    assert calls[-1]["agents_after"] == []  # the env dropped its agents; the final observations remain
    assert (np.abs(ts.obs).sum(axis=1) > 0).all()
    with pytest.raises(RuntimeError, match="reset"):
        env.step(random_actions(env, rng))
    env.close()


@pytest.mark.parametrize("continuous", [True, False], ids=["continuous", "discrete"])
def test_seeded_reset(continuous):
    env, other = SimpleSpread(continuous=continuous), SimpleSpread(continuous=continuous)
    rng = np.random.default_rng(3)
    actions = [random_actions(env, rng) for _ in range(5)]
    a, b = env.reset(seed=11), other.reset(seed=11)
    np.testing.assert_array_equal(a.obs, b.obs)
    np.testing.assert_array_equal(a.state, b.state)
    for u in actions:
        a, b = env.step(u), other.step(u)
        np.testing.assert_array_equal(a.obs, b.obs)
        np.testing.assert_array_equal(a.rewards, b.rewards)
    first = env.reset(seed=11).obs
    np.testing.assert_array_equal(first, other.reset(seed=11).obs)
    assert not np.array_equal(env.reset(seed=12).obs, first)
    env.close()
    other.close()


def test_continuous_actions_map_to_box_bounds(monkeypatch):
    env = SimpleSpread(continuous=True)
    calls = record_steps(env, monkeypatch)
    env.reset(seed=0)
    for value, bound in ((-1.0, "low"), (1.0, "high")):
        env.step(np.full((3, 5), value, np.float32))
        for a in env.agents:
            space, sent = env.env.action_space(a), calls[-1]["actions"][a]
            assert sent.shape == space.shape and sent.dtype == space.dtype and space.contains(sent)
            np.testing.assert_array_equal(sent, getattr(space, bound))
    mid = env.env_actions(np.zeros((3, 5)))
    assert all(np.allclose(v, 0.5) for v in mid.values())
    assert all(np.allclose(v, 1.0) for v in env.env_actions(np.full((3, 5), 4.0)).values())  # clipped
    with pytest.raises(ValueError, match="shape"):
        env.env_actions(np.zeros((3, 4)))
    env.close()


def test_discrete_actions_pass_through(monkeypatch):
    env = SimpleSpread(continuous=False)
    calls = record_steps(env, monkeypatch)
    env.reset(seed=0)
    env.step(np.array([0, 2, 4]))
    assert calls[-1]["actions"] == {"agent_0": 0, "agent_1": 2, "agent_2": 4}
    for bad in (np.array([0, 1, 5]), np.array([-1, 0, 0]), np.array([0.5, 1, 2]), np.array([0, 1])):
        with pytest.raises(ValueError, match="ints"):
            env.step(bad)
    env.close()


@pytest.mark.parametrize(
    "kwargs,bad",
    [
        ({"n_agents": 0}, "n_agents"),
        ({"max_cycles": 0}, "max_cycles"),
        ({"n_agents": 2.5}, "n_agents"),
        ({"local_ratio": 1.5}, "local_ratio"),
    ],
)
def test_bad_arguments_are_refused(kwargs, bad):
    with pytest.raises(ValueError, match=bad):
        SimpleSpread(**kwargs)


def test_the_scripted_controller_assigns_landmarks_by_least_total_distance_and_steers_to_them():
    """By hand for one observation: the permutation of least total distance, then a PD force;
    mpe2's u_x = a[2] - a[1], u_y = a[4] - a[3] with a in [0, 1] (the adapter's [-1, 1])."""
    import itertools

    from recipe.envs.mpe import SCRIPT_KD, SCRIPT_KP

    env = SimpleSpread(continuous=True)
    ts = env.reset(seed=3)
    ts = env.step(np.random.default_rng(0).uniform(-1, 1, (3, 5)))  # some velocity
    actions = env.scripted_actions()
    for i, o in enumerate(ts.obs.astype(np.float64)):
        landmarks = o[4:10].reshape(3, 2)
        agents = np.vstack([np.zeros(2), o[10:14].reshape(2, 2)])
        best = min(itertools.permutations(range(3)), key=lambda p: sum(np.linalg.norm(agents[k] - landmarks[p[k]]) for k in range(3)))
        force = SCRIPT_KP * landmarks[best[0]] - SCRIPT_KD * o[0:2]
        push = np.array([0.0, max(-force[0], 0), max(force[0], 0), max(-force[1], 0), max(force[1], 0)]).clip(0, 1)
        np.testing.assert_allclose(actions[i], 2 * push - 1, atol=1e-6)
    discrete = SimpleSpread(continuous=False)
    discrete.reset(seed=3)
    assert discrete.scripted_actions().shape == (3,)
    env.close()
    discrete.close()


def test_the_scripted_controller_covers_the_landmarks_far_better_than_random():
    from recipe.data.build import rollout
    from recipe.data.steps import episode_stats
    from recipe.evaluate import random_episode_return

    env = SimpleSpread(continuous=True)
    steps = rollout(env, [(["scripted"], [0.1], 20, None)], seed=0)
    scripted = episode_stats(steps["rewards"], steps["terminated"], steps["truncated"])[0].mean()
    random = np.mean([random_episode_return(env, seed) for seed in range(20)])
    assert scripted > -10 > -20 > random  # measured: about -6 against -26 (results/behaviour/simple_spread_range.txt)
    env.close()
