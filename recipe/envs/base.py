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


def pad_observations(per_agent: list[np.ndarray], obs_dim: int) -> np.ndarray:
    """Per-agent observations of different sizes -> [N, obs_dim] float32, zero padded."""
    out = np.zeros((len(per_agent), obs_dim), dtype=np.float32)
    for i, o in enumerate(per_agent):
        out[i, : len(o)] = o
    return out
