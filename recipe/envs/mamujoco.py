"""Multi-Agent MuJoCo (gymnasium_robotics.mamujoco_v1, v5 bodies) behind the one interface.

Each agent drives a few joints of one robot; every agent receives the same (shared) reward,
repeated per agent. Observations are float64 in the env and are cast to float32 and zero padded
to the largest agent's size (3hopper: 8, 9, 8). Continuous actions in [-1, 1] are rescaled
linearly to each agent's Box bounds ([-1, 1] for Ant, Hopper and HalfCheetah, so the map is the
identity there; Humanoid's [-0.4, 0.4] is not). Where agents drive different numbers of joints
(e.g. Humanoid 9|8), spec.action_dim is the largest and an agent's surplus dimensions are ignored.

MuJoCo writes MUJOCO_LOG.TXT into the working directory on a warning (HalfCheetah-v5's model
raises a deprecation warning when compiled): while a model is built here, MuJoCo's warnings go to
this module's logger instead; a warning raised later by the simulation still writes the file.

`enable_fast_steps()` (what evaluation copies use) steps the body directly: each agent's
observation is a fixed gather of the body's own observation (the global state), so one index map
computed once replaces gymnasium-robotics' per-step, per-agent build_obs, and one more maps the
agents' actions onto the actuators. Only for configurations whose TimeSteps
tests/test_evaluate_vectorized.py proves equal to the default path's, bit for bit (the paper's).
"""

from __future__ import annotations

import contextlib
import logging
from typing import NamedTuple

import numpy as np

from recipe.envs.base import EnvSpec, ParallelEnvAdapter, TimeStep, pad_observations, to_box

# The paper's tasks: name -> (scenario, agent_conf).
PAPER_TASKS: dict[str, tuple[str, str]] = {
    "2ant": ("Ant", "2x4"),
    "3hopper": ("Hopper", "3x1"),
    "6halfcheetah": ("HalfCheetah", "6x1"),
}

# Scenarios gymnasium-robotics 1.4 documents (a hint for error messages, not a gate).
KNOWN_SCENARIOS = (
    "Ant",
    "HalfCheetah",
    "Hopper",
    "Humanoid",
    "HumanoidStandup",
    "Reacher",
    "Swimmer",
    "Pusher",
    "Walker2d",
    "InvertedPendulum",
    "InvertedDoublePendulum",
    "ManySegmentSwimmer",
    "ManySegmentAnt",
    "CoupledHalfCheetah",
)
DEFAULT_EPISODE_LIMIT = 1000
logger = logging.getLogger(__name__)


def _log_mujoco_warning(message: str) -> None:
    (logger.debug if "deprecated" in message else logger.warning)("MuJoCo: %s", message)


@contextlib.contextmanager
def _mujoco_warnings_to_logger():
    """Route MuJoCo's warnings to the logger (not stdout + MUJOCO_LOG.TXT), then restore the hook."""
    import mujoco

    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(_log_mujoco_warning)
    try:
        yield
    finally:
        mujoco.set_mju_user_warning(previous)


def _import_gymnasium_robotics() -> None:
    """gymnasium-robotics prints Farama's notice about its Adroit environments (none used here) to
    stderr when first imported; it goes to this module's logger, so a user's error stays one line."""
    import io
    import sys

    if "gymnasium_robotics" not in sys.modules:
        with contextlib.redirect_stderr(io.StringIO()) as notice:
            import gymnasium_robotics  # noqa: F401
        if notice.getvalue().strip():
            logger.debug("gymnasium-robotics: %s", notice.getvalue().strip())


def _check_names(scenario: str, agent_conf: str) -> None:
    """Refuse an unknown scenario or factorization before a MuJoCo model is built."""
    _import_gymnasium_robotics()
    from gymnasium_robotics.envs.multiagent_mujoco.obsk import get_parts_and_edges

    if not isinstance(scenario, str) or not scenario:
        raise ValueError(f"MaMuJoCo: scenario must be a non-empty string, got {scenario!r}")
    if not isinstance(agent_conf, str) or not agent_conf:
        raise ValueError(f"MaMuJoCo: agent_conf must be a non-empty string such as '2x4', got {agent_conf!r}")
    try:
        get_parts_and_edges(scenario, agent_conf)
    except Exception as e:  # gymnasium-robotics raises bare Exception for both cases
        if "environment" in str(e):
            raise ValueError(f"MaMuJoCo: unknown scenario {scenario!r}; known: {', '.join(KNOWN_SCENARIOS)}") from None
        raise ValueError(
            f"MaMuJoCo: unknown agent_conf {agent_conf!r} for scenario {scenario!r} (e.g. Ant 2x4, Hopper 3x1, "
            f"HalfCheetah 6x1, Walker2d 2x3)"
        ) from None


class _IndexMaps(NamedTuple):
    """enable_fast_steps()'s maps: agent rows[m]'s action cols[m] drives actuator actuators[m] within
    [low[m], high[m]]; agent i's observation is padded[gather[i]], padded = the state and one zero."""

    rows: np.ndarray
    cols: np.ndarray
    actuators: np.ndarray
    low: np.ndarray
    high: np.ndarray
    gather: np.ndarray
    padded: np.ndarray


class MaMuJoCo(ParallelEnvAdapter):
    """`MaMuJoCo("Ant", "2x4")`; extra keyword arguments go to `mamujoco_v1.parallel_env` (e.g.
    `gym_env=gymnasium.make("Ant-v4")`, `local_categories=...` for v4 bodies)."""

    def __init__(self, scenario: str, agent_conf: str, agent_obsk: int = 1, **env_kwargs) -> None:
        self._fast: _IndexMaps | None = None
        self._env_kwargs = dict(env_kwargs)
        _check_names(scenario, agent_conf)
        from gymnasium_robotics import mamujoco_v1

        if not isinstance(agent_obsk, (int, np.integer)) or isinstance(agent_obsk, bool) or agent_obsk < 0:
            raise ValueError(f"MaMuJoCo: agent_obsk must be an int >= 0, got {agent_obsk!r}")
        self.scenario, self.agent_conf, self.agent_obsk = scenario, agent_conf, int(agent_obsk)
        try:
            with _mujoco_warnings_to_logger():
                self.env = mamujoco_v1.parallel_env(scenario=scenario, agent_conf=agent_conf, agent_obsk=self.agent_obsk, **env_kwargs)
        except Exception as e:
            raise ValueError(f"MaMuJoCo: could not build scenario {scenario!r} with agent_conf {agent_conf!r}: {e}") from e
        self.agents: list[str] = list(self.env.possible_agents)
        obs_dims = tuple(int(self.env.observation_space(a).shape[0]) for a in self.agents)
        act_dims = tuple(int(self.env.action_space(a).shape[0]) for a in self.agents)
        self.action_dims = act_dims
        self._low = [np.asarray(self.env.action_space(a).low, dtype=np.float64) for a in self.agents]
        self._high = [np.asarray(self.env.action_space(a).high, dtype=np.float64) for a in self.agents]
        single = self.env.single_agent_env
        limit = getattr(getattr(single, "spec", None), "max_episode_steps", None) or getattr(single, "_max_episode_steps", None)
        self.spec = EnvSpec(
            n_agents=len(self.agents),
            obs_dims=obs_dims,
            state_dim=int(np.asarray(self.env.state()).shape[0]),
            action_dim=max(act_dims),
            discrete=False,
            episode_limit=int(limit or DEFAULT_EPISODE_LIMIT),
        )
        self._legal = np.ones((self.spec.n_agents, self.spec.action_dim), dtype=bool)

    def __repr__(self) -> str:
        return f"MaMuJoCo({self.scenario!r}, {self.agent_conf!r}, agent_obsk={self.agent_obsk})"

    def _checked(self, actions: np.ndarray) -> np.ndarray:
        a = np.asarray(actions, dtype=np.float64)
        n, dim = self.spec.n_agents, self.spec.action_dim
        if a.shape != (n, dim):
            raise ValueError(f"{self!r}: actions must have shape {(n, dim)}, got {a.shape}")
        if not np.isfinite(a).all():
            raise ValueError(f"{self!r}: actions must be finite, got {a}")
        return a

    def env_actions(self, actions: np.ndarray) -> dict[str, np.ndarray]:
        """[N, A] in [-1, 1] (clipped) -> {agent: action in its Box bounds}, linearly."""
        a = self._checked(actions)
        return {
            agent: to_box(a[i, : self.action_dims[i]], self._low[i], self._high[i]).astype(np.float32)
            for i, agent in enumerate(self.agents)
        }

    def _timestep(self, obs: dict, rewards: dict | None = None, terminated: bool = False, truncated: bool = False) -> TimeStep:
        n = self.spec.n_agents
        r = np.zeros(n, np.float32) if rewards is None else np.array([rewards[a] for a in self.agents], np.float32)
        return TimeStep(
            obs=pad_observations([np.asarray(obs[a]) for a in self.agents], self.spec.obs_dim),
            state=np.asarray(self.env.state(), dtype=np.float32),
            legal=self._legal.copy(),
            rewards=r,
            terminated=bool(terminated),
            truncated=bool(truncated),
        )

    def enable_fast_steps(self) -> bool:
        """Step with index maps from now on (see the module docstring), where proven: the paper's
        tasks at agent_obsk 1 with no other env arguments. True if enabled. The pettingzoo env's own
        step() is bypassed then (its `agents` list is not emptied at an episode's end)."""
        env = self.env
        if self._fast is not None:
            return True
        proven = (self.scenario, self.agent_conf) in PAPER_TASKS.values() and self.agent_obsk == 1 and not self._env_kwargs
        if not proven or env.observation_factorization is None:
            return False
        pairs = [(i, j, node.act_ids) for i, part in enumerate(env.agent_action_partitions) for j, node in enumerate(part)]
        rows, cols, actuators = np.array(pairs).T
        if sorted(actuators.tolist()) != list(range(env.single_agent_env.action_space.shape[0])):
            return False
        gather = np.full((self.spec.n_agents, self.spec.obs_dim), self.spec.state_dim)  # the padding reads the zero
        for i, agent in enumerate(self.agents):
            index = np.asarray(env.observation_factorization[agent])  # gymnasium-robotics' own map of the state
            gather[i, : len(index)] = index
        low = np.array([self._low[i][j] for i, j in zip(rows, cols, strict=True)])
        high = np.array([self._high[i][j] for i, j in zip(rows, cols, strict=True)])
        self._fast = _IndexMaps(rows, cols, actuators, low, high, gather, np.zeros(self.spec.state_dim + 1))
        return True

    def step(self, actions: np.ndarray) -> TimeStep:
        if self._fast is None:
            return super().step(actions)
        if not self._running:
            raise RuntimeError(f"{self!r}: call reset() before step() (and again after the episode ends)")
        m = self._fast
        flat = np.empty(len(m.actuators))  # what map_local_actions_to_global_action makes of env_actions(actions)
        flat[m.actuators] = to_box(self._checked(actions)[m.rows, m.cols], m.low, m.high).astype(np.float32)
        state, reward, terminated, truncated, _ = self.env.single_agent_env.step(flat)
        self._running = not (terminated or truncated)
        m.padded[:-1] = state
        rewards = np.empty(self.spec.n_agents, np.float32)
        rewards.fill(reward)
        return TimeStep(
            obs=m.padded[m.gather].astype(np.float32),
            state=np.asarray(state, dtype=np.float32),
            legal=self._legal.copy(),
            rewards=rewards,
            terminated=bool(terminated),
            truncated=bool(truncated),
        )
