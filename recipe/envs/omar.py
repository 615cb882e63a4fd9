"""The OMAR layout of simple_spread: the environment the paper's MPE data was recorded in (OMAR,
Pan et al. 2022, on its own copy of OpenAI's particle envs; republished by OG-MARL as
`omar/mpe/simple_spread`), rebuilt on mpe2's simple_spread_v3 world, whose physics, reset and
observations are the same (ling-pan/OMAR multiagent-particle-envs/multiagent/scenarios/simple_spread.py):

- Observations (18 per agent, the same order as mpe2's): own velocity, own position, the three
  landmarks and the two other agents relative to it, the others' (silent, zero) messages. The
  state is mpe2's: the three observations concatenated (54).
- Actions: a 2-D force per agent in [-1, 1] (OMAR's continuous actions, times 5 in the world),
  fed to mpe2 as its 5-dim [0, 1] form [0, max(-u_x, 0), max(u_x, 0), max(-u_y, 0), max(u_y, 0)].
- Reward (OMAR's own, not mpe2's negative distances): each agent gets the sum over landmarks of
  min(1 / distance of the closest agent, 10), minus 5 per other agent it collides with. The team
  reward is their mean, as OMAR's evaluation and the paper's references (159.8 / 516.8) take it.
- 25 steps, then a truncation (the recorded data stores it as a terminal; the reader undoes it).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from recipe.envs.base import TimeStep
from recipe.envs.mpe import SimpleSpread, scripted_forces

MAX_INVERSE_DISTANCE = 10.0
COLLISION_PENALTY = 5.0
SENSITIVITY = 5.0  # the world's force per unit of action (mpe2's and OMAR's)


class OmarSpread(SimpleSpread):
    def __init__(self) -> None:
        super().__init__(continuous=True, n_agents=3, max_cycles=25)
        self.spec = replace(self.spec, action_dim=2)
        self._legal = np.ones((self.spec.n_agents, 2), dtype=bool)
        self.world = self.env.unwrapped.world

    def __repr__(self) -> str:
        return "OmarSpread()"

    signature = SimpleSpread.signature  # OMAR's recording keeps mpe2's observations (silent agents, one world, state = concat)

    def scripted_actions(self) -> np.ndarray:
        """The scripted controller's forces as this layout's 2-D actions."""
        return np.clip(scripted_forces(self._obs, self.n_agents), -1.0, 1.0).astype(np.float32)

    def env_actions(self, actions: np.ndarray) -> dict:
        a = np.asarray(actions, np.float64)
        if a.shape != (self.spec.n_agents, 2) or not np.isfinite(a).all():
            raise ValueError(f"{self!r}: actions must be finite with shape {(self.spec.n_agents, 2)}, got shape {a.shape}")
        u = np.clip(a, -1.0, 1.0)
        five = np.stack(
            [np.zeros(len(u)), np.maximum(-u[:, 0], 0), np.maximum(u[:, 0], 0), np.maximum(-u[:, 1], 0), np.maximum(u[:, 1], 0)], 1
        )
        return {agent: five[i].astype(np.float32) for i, agent in enumerate(self.agents)}

    def omar_rewards(self) -> np.ndarray:
        """[N] OMAR's reward of every agent in the world's current positions."""
        agents = np.array([a.state.p_pos for a in self.world.agents])  # [N, 2]
        landmarks = np.array([lm.state.p_pos for lm in self.world.landmarks])  # [L, 2]
        closest = np.linalg.norm(agents[None] - landmarks[:, None], axis=-1).min(1)  # [L]
        cover = np.minimum(1.0 / closest, MAX_INVERSE_DISTANCE).sum()
        apart = np.linalg.norm(agents[:, None] - agents[None], axis=-1)
        sizes = np.array([a.size for a in self.world.agents])
        collisions = ((apart < sizes[:, None] + sizes[None]) & ~np.eye(len(agents), dtype=bool)).sum(1)
        return (cover - COLLISION_PENALTY * collisions).astype(np.float32)

    def _timestep(self, obs: dict, rewards: dict | None = None, terminated: bool = False, truncated: bool = False) -> TimeStep:
        ts = super()._timestep(obs, rewards, terminated, truncated)
        if rewards is not None:
            ts.rewards = self.omar_rewards()
        return ts

    def replay_rewards(self, obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """The team reward this environment gives for recorded steps: each step's world is rebuilt
        from its observations (positions and velocities), moved by its recorded actions, and
        rewarded. obs [T, N, O], actions [T, N, 2] -> [T]."""
        self.reset(seed=0)
        world, n = self.world, self.spec.n_agents
        rewards = np.empty(len(obs))
        for t in range(len(obs)):
            for i, agent in enumerate(world.agents):
                agent.state.p_vel = np.array(obs[t, i, 0:2], np.float64)
                agent.state.p_pos = np.array(obs[t, i, 2:4], np.float64)
                agent.action.u = SENSITIVITY * np.clip(np.asarray(actions[t, i], np.float64), -1.0, 1.0)
                agent.action.c = np.zeros(world.dim_c)
            for k, landmark in enumerate(world.landmarks):
                landmark.state.p_pos = np.array(obs[t, 0, 4 + 2 * k : 6 + 2 * k] + obs[t, 0, 2:4], np.float64)
            world.step()
            rewards[t] = self.omar_rewards()[:n].mean()
        self._running = False
        return rewards
