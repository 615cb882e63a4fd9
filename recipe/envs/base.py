"""The one environment interface: all agents step together, with per-agent observations, a global
state, legal actions and a team of per-agent rewards; terminated is kept apart from truncated."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class EnvSpec:
    n_agents: int
    obs_dims: tuple[int, ...]  # per agent; agents may differ
    state_dim: int
    action_dim: int  # continuous dimensions, or number of discrete actions
    discrete: bool
    episode_limit: int

    @property
    def obs_dim(self) -> int:
        """The largest agent's observation size: everything is padded to it."""
        return max(self.obs_dims)


@dataclass
class TimeStep:
    obs: np.ndarray  # [N, O] float32, padded to spec.obs_dim
    state: np.ndarray  # [S] float32
    legal: np.ndarray  # [N, A] bool
    rewards: np.ndarray  # [N] float32 reward received by each agent on the step that led here
    terminated: bool = False
    truncated: bool = False

    @property
    def last(self) -> bool:
        return self.terminated or self.truncated


class MultiAgentEnv(ABC):
    spec: EnvSpec

    @abstractmethod
    def reset(self, seed: int | None = None) -> TimeStep: ...

    @abstractmethod
    def step(self, actions: np.ndarray) -> TimeStep:
        """actions: [N] int (discrete) or [N, A] float (continuous)."""

    def close(self) -> None:  # noqa: B027 - optional hook
        pass


class ParallelEnvAdapter(MultiAgentEnv):
    """reset/step/close over a PettingZoo parallel env `self.env`; subclasses turn our actions
    into the env's (`env_actions`) and the env's outputs into a TimeStep (`_timestep`)."""

    env: object
    _running = False

    def env_actions(self, actions: np.ndarray) -> dict:
        raise NotImplementedError

    def _timestep(self, obs: dict, rewards: dict | None = None, terminated: bool = False, truncated: bool = False) -> TimeStep:
        raise NotImplementedError

    def reset(self, seed: int | None = None) -> TimeStep:
        obs, _ = self.env.reset(seed=None if seed is None else int(seed))
        self._running = True
        return self._timestep(obs)

    def step(self, actions: np.ndarray) -> TimeStep:
        if not self._running:
            raise RuntimeError(f"{self!r}: call reset() before step() (and again after the episode ends)")
        obs, rewards, terms, truncs, _ = self.env.step(self.env_actions(actions))
        terminated, truncated = any(terms.values()), any(truncs.values())
        # After a terminal step env.agents is empty, but obs still holds every agent's final observation.
        self._running = not (terminated or truncated)
        return self._timestep(obs, rewards, terminated, truncated)

    def close(self) -> None:
        self.env.close()


def to_box(actions: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """Actions in [-1, 1] (clipped) -> linearly into [low, high]."""
    return low + (np.clip(actions, -1.0, 1.0) + 1.0) * 0.5 * (high - low)


def pad_observations(per_agent: list[np.ndarray], obs_dim: int) -> np.ndarray:
    """Per-agent observations of different sizes -> [N, obs_dim] float32, zero padded."""
    out = np.zeros((len(per_agent), obs_dim), dtype=np.float32)
    for i, o in enumerate(per_agent):
        out[i, : len(o)] = o
    return out
