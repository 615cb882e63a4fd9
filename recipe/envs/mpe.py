"""MPE simple_spread (mpe2.simple_spread_v3) behind the one interface.

N agents cover N landmarks. Each agent's reward mixes the shared coverage reward with its own
collision penalty (local_ratio=0.5), so per-agent rewards differ. The episode always runs
max_cycles steps and ends in a truncation, never a termination.

Continuous: the env's Box(0, 1, (5,)) per agent ([no-op, left, right, down, up] forces); actions
in [-1, 1] are mapped linearly onto it (-1 -> 0, +1 -> 1). Discrete: Discrete(5), all legal.
"""

from __future__ import annotations

import functools
import itertools

import numpy as np

from recipe.envs.base import EnvSpec, ParallelEnvAdapter, TimeStep, pad_observations, to_box

SCRIPT_KP, SCRIPT_KD = 8.0, 2.0  # the scripted controller's PD gains (scripts/behaviour/simple_spread_range.py)


def scripted_forces(obs: np.ndarray, n: int) -> np.ndarray:
    """[N, O] mpe2 observations (velocity, position, landmarks relative, other agents relative,
    messages) -> [N, 2] forces: every agent finds, from its own observation, the assignment of
    agents to landmarks with the least total distance (each finds the same one) and steers to its
    landmark with a PD law."""
    obs = np.asarray(obs, np.float64)
    velocity, landmarks = obs[:, 0:2], obs[:, 4 : 4 + 2 * n].reshape(-1, n, 2)
    others = obs[:, 4 + 2 * n : 4 + 2 * n + 2 * (n - 1)].reshape(-1, n - 1, 2)
    agents = np.concatenate([np.zeros_like(others[:, :1]), others], 1)  # [N, n, 2], itself first
    distance = np.linalg.norm(agents[:, :, None] - landmarks[:, None], axis=-1)  # [N, agent, landmark]
    orders = _permutations(n)  # [n!, n]: landmark of each agent
    best = orders[distance[:, np.arange(n), orders].sum(-1).argmin(-1)]  # [N, n], ties to the first order
    return SCRIPT_KP * landmarks[np.arange(len(obs)), best[:, 0]] - SCRIPT_KD * velocity


@functools.cache
def _permutations(n: int) -> np.ndarray:
    return np.array(list(itertools.permutations(range(n))))


class SimpleSpread(ParallelEnvAdapter):
    def __init__(self, continuous: bool = True, n_agents: int = 3, max_cycles: int = 25, local_ratio: float = 0.5) -> None:
        from mpe2 import simple_spread_v3

        for name, value in (("n_agents", n_agents), ("max_cycles", max_cycles)):
            if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 1:
                raise ValueError(f"SimpleSpread: {name} must be an int >= 1, got {value!r}")
        if not 0.0 <= float(local_ratio) <= 1.0:
            raise ValueError(f"SimpleSpread: local_ratio must lie in [0, 1], got {local_ratio!r}")
        self.continuous, self.n_agents = bool(continuous), int(n_agents)
        self.max_cycles, self.local_ratio = int(max_cycles), float(local_ratio)
        self.env = simple_spread_v3.parallel_env(
            N=self.n_agents, local_ratio=self.local_ratio, max_cycles=self.max_cycles, continuous_actions=self.continuous
        )
        self.agents: list[str] = list(self.env.possible_agents)
        spaces = [self.env.action_space(a) for a in self.agents]
        if self.continuous:
            self._low = np.stack([np.asarray(s.low, np.float64) for s in spaces])
            self._high = np.stack([np.asarray(s.high, np.float64) for s in spaces])
            action_dim = int(self._low.shape[1])
        else:
            action_dim = int(spaces[0].n)
        self.spec = EnvSpec(
            n_agents=len(self.agents),
            obs_dims=tuple(int(self.env.observation_space(a).shape[0]) for a in self.agents),
            state_dim=int(self.env.state_space.shape[0]),
            action_dim=action_dim,
            discrete=not self.continuous,
            episode_limit=self.max_cycles,
        )
        self._legal = np.ones((self.spec.n_agents, self.spec.action_dim), dtype=bool)

    def __repr__(self) -> str:
        return f"SimpleSpread(continuous={self.continuous}, n_agents={self.n_agents}, max_cycles={self.max_cycles})"

    def scripted_actions(self) -> np.ndarray:
        """The `scripted` behaviour policy of the built tiers (scripted_forces) at the current step:
        continuous [N, 5] in [-1, 1] ([no-op, left, right, down, up], mpe2's u_x = a[2] - a[1],
        u_y = a[4] - a[3]); discrete [N], the direction of the force's largest component."""
        f = scripted_forces(self._obs, self.n_agents)
        push = np.stack([np.zeros(len(f)), -f[:, 0], f[:, 0], -f[:, 1], f[:, 1]], 1).clip(0.0, 1.0)
        return push.argmax(-1) if not self.continuous else (2.0 * push - 1.0).astype(np.float32)

    def env_actions(self, actions: np.ndarray) -> dict:
        """Continuous [N, A] in [-1, 1] (clipped) -> {agent: float32 in [low, high]};
        discrete [N] ints -> {agent: int}."""
        n, dim = self.spec.n_agents, self.spec.action_dim
        a = np.asarray(actions)
        if not self.continuous:
            a = a.reshape(-1) if a.size == n else a
            if a.shape != (n,) or not np.all(np.equal(np.mod(a, 1), 0)) or a.min() < 0 or a.max() >= dim:
                raise ValueError(f"{self!r}: actions must be {n} ints in [0, {dim}), got {actions!r}")
            return {agent: int(a[i]) for i, agent in enumerate(self.agents)}
        a = a.astype(np.float64)
        if a.shape != (n, dim) or not np.isfinite(a).all():
            raise ValueError(f"{self!r}: actions must be finite with shape {(n, dim)}, got shape {a.shape}")
        scaled = to_box(a, self._low, self._high)
        return {agent: scaled[i].astype(np.float32) for i, agent in enumerate(self.agents)}

    def _timestep(self, obs: dict, rewards: dict | None = None, terminated: bool = False, truncated: bool = False) -> TimeStep:
        raw = self.env.unwrapped
        per_agent = [np.asarray(obs[a]) if a in obs else raw.observe(a) for a in self.agents]
        r = np.zeros(self.spec.n_agents, np.float32)
        if rewards is not None:
            r[:] = [rewards.get(a, 0.0) for a in self.agents]
        self._obs = pad_observations(per_agent, self.spec.obs_dim)  # what the scripted controller reads
        return TimeStep(
            obs=pad_observations(per_agent, self.spec.obs_dim),
            state=np.asarray(self.env.state(), dtype=np.float32),
            legal=self._legal.copy(),
            rewards=r,
            terminated=bool(terminated),
            truncated=bool(truncated),
        )

    def signature(self, obs: np.ndarray, state: np.ndarray) -> list[tuple[str, bool, str]]:
        """What data recorded in this layout must show: silent agents (zero message slots), one world
        seen by every agent (the landmarks' absolute positions agree), the state = the observations
        concatenated. obs [T, N, O], state [T, N * O]; O = 2 + 2 + 2N landmarks + 4(N - 1) others."""
        obs, state, n = np.asarray(obs, np.float64), np.asarray(state, np.float64), self.spec.n_agents
        messages = np.abs(obs[..., 4 + 2 * n + 2 * (n - 1) :]).max(initial=0.0)
        landmarks = obs[..., 4 : 4 + 2 * n] + np.tile(obs[..., 2:4], n)  # [T, N, 2N] absolute
        spread = np.abs(landmarks - landmarks[:, :1]).max()
        concat = np.abs(state - obs.reshape(len(obs), -1)).max()
        return [
            ("silent agents", messages < 1e-6, f"max |message| {messages:.2g}"),
            ("one world seen by all agents", spread < 1e-3, f"max spread of landmark positions {spread:.2g}"),
            ("state = observations concatenated", concat < 1e-4, f"max |state - concat(obs)| {concat:.2g}"),
        ]
