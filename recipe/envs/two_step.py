"""The paper's two-step coordination game (appendix "Two-step coordination game").

Two agents, three states, binary actions, two steps. In s1 agent A's action picks the next state:
0 -> s2-1, the safe state (payoff 7 for every joint action); 1 -> s2-2, the risky state with
payoffs [[0, 1], [1, 8]] indexed by (u_A, u_B). Agent B's first action changes nothing.
Both agents observe the state one-hot, which is also the global state.
"""

from __future__ import annotations

import itertools

import numpy as np

from recipe.envs.base import EnvSpec, MultiAgentEnv, TimeStep

STATE_NAMES = ("s1", "s2-1 (safe)", "s2-2 (risky)")
PAYOFFS = {1: np.full((2, 2), 7.0), 2: np.array([[0.0, 1.0], [1.0, 8.0]])}
SPEC = EnvSpec(n_agents=2, obs_dims=(3, 3), state_dim=3, action_dim=2, discrete=True, episode_limit=2)


def _one_hot(state: int) -> np.ndarray:
    return np.eye(3, dtype=np.float32)[state]


class TwoStepGame(MultiAgentEnv):
    spec = SPEC

    def __init__(self) -> None:
        self._state = 0

    def _timestep(self, reward: float = 0.0, terminated: bool = False) -> TimeStep:
        s = _one_hot(self._state)
        return TimeStep(
            obs=np.stack([s, s]),
            state=s,
            legal=np.ones((2, 2), dtype=bool),
            rewards=np.full(2, reward, dtype=np.float32),
            terminated=terminated,
        )

    def reset(self, seed: int | None = None) -> TimeStep:
        self._state = 0
        return self._timestep()

    def step(self, actions: np.ndarray) -> TimeStep:
        u_a, u_b = (int(a) for a in np.asarray(actions).reshape(2))
        if self._state == 0:
            self._state = 1 + u_a
            return self._timestep()
        return self._timestep(float(PAYOFFS[self._state][u_a, u_b]), terminated=True)


def uniform_dataset_arrays() -> dict[str, np.ndarray]:
    """Every joint action equally covered: the 16 episodes (u1_A, u1_B, u2_A, u2_B), 32 steps."""
    steps: dict[str, list] = {k: [] for k in ("obs", "state", "actions", "legal", "rewards", "terminated", "truncated")}
    env = TwoStepGame()
    for u1a, u1b, u2a, u2b in itertools.product((0, 1), repeat=4):
        ts = env.reset()
        for joint in ((u1a, u1b), (u2a, u2b)):
            nxt = env.step(np.array(joint))
            steps["obs"].append(ts.obs)
            steps["state"].append(ts.state)
            steps["actions"].append(np.eye(2, dtype=np.float32)[list(joint)])
            steps["legal"].append(ts.legal)
            steps["rewards"].append(nxt.rewards)
            steps["terminated"].append(nxt.terminated)
            steps["truncated"].append(nxt.truncated)
            ts = nxt
    return {k: np.asarray(v) for k, v in steps.items()}
