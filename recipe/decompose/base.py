"""The value-decomposition interface: Q values per value group, shapes checked once here.

Joint decompositions (cen, mix, vdn) give one group, Q_tot(s, u), trained on the team reward
(the mean of per-agent rewards). Decentralized critics give one group per agent, each trained on
its agent's own reward.
"""

from __future__ import annotations

import torch
from torch import nn

from recipe.decompose import DecompositionOption
from recipe.envs.base import EnvSpec
from recipe.nets import EnsembleMLP, with_agent_ids


class Decomposition(DecompositionOption, nn.Module):
    n_groups: int = 1  # K

    def __init__(self, spec: EnvSpec, hidden_dim: int, hidden_layers: int, heads: int, layernorm: bool):
        super().__init__()
        self.spec, self.heads = spec, heads

    def __init_subclass__(cls, **kwargs):
        """has_local, derived (its declaration must agree): `local` and `mix_local` are defined by
        the class whose `q_values` the option computes, or below it. A mixer that changes Q but
        inherits its parent's per-agent methods would give OMIGA another mixer's V_tot, so it has
        none until it defines its own."""
        super().__init_subclass__(**kwargs)

        def owner(method: str) -> type:
            return next(c for c in cls.__mro__ if method in vars(c))

        q = owner("q_values")
        cls.has_local = all(owner(m) is not Decomposition and issubclass(owner(m), q) for m in ("local", "mix_local"))

    @classmethod
    def build(cls, cfg, spec: EnvSpec) -> Decomposition:
        """The option for a RunConfig: its critic networks at the run's sizes."""
        return cls(spec, cfg.hidden_dim, cfg.hidden_layers, cfg.critic_heads, cfg.critic_layernorm)

    def forward(self, obs: torch.Tensor, state: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """[B, N, O], [B, S], [B, N, A] -> Q [H, B, K]."""
        return self.checked(self.q_values(obs, state, actions), obs)

    def checked(self, q: torch.Tensor, obs: torch.Tensor) -> torch.Tensor:
        expected = (self.heads, obs.shape[0], self.n_groups)
        if q.shape != expected:
            raise RuntimeError(f"{type(self).__name__} returned Q of shape {tuple(q.shape)}, expected {expected}")
        return q

    def q_and_gain(self, obs: torch.Tensor, state: torch.Tensor, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        """Q [H, B, K] and the mixer's gain sum_a dQ_tot/dQ^a [H, B] (None: no mixer to measure)."""
        return self(obs, state, actions), None

    def local(self, obs: torch.Tensor, state: torch.Tensor, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Per-agent utilities Q^a [H, B, N] and their weights in the decomposition dQ_k/dQ^a [H, B, N]:
        OMIGA's w_a(s); 1 for VDN and dec, the local slope for a non-linear mixer."""
        raise NotImplementedError(f"decomposition '{self.name}' has no per-agent utilities")

    def mix_local(self, values: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        """The decomposition applied to per-agent values [B, N] -> [B, K] (OMIGA's V_tot)."""
        raise NotImplementedError(f"decomposition '{self.name}' has no per-agent utilities")

    def fit(self, states: torch.Tensor) -> None:
        """Statistics of the offline dataset's global states [T, S], before training (mix's stabilizers)."""

    def gain_penalty(self, gain: torch.Tensor) -> torch.Tensor:
        """What a mixer stabilizer adds to the critic's loss (mix only)."""
        return gain.new_zeros(())

    def q_values(self, obs: torch.Tensor, state: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError

    def group_rewards(self, rewards: torch.Tensor) -> torch.Tensor:
        """[B, N] -> [B, K]: the team reward R = mean of per-agent rewards."""
        return rewards.mean(-1, keepdim=True)

    @property
    def value_input_dim(self) -> int:
        return self.spec.state_dim

    def value_input(self, obs: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        """What a state value V of each group sees (IQL): the global state, [B, K, D]."""
        return state.unsqueeze(1)


class AgentUtilities(nn.Module):
    """Per-agent Q^a(o^a, u^a), one network shared by all agents (agent id on the input)."""

    def __init__(self, spec: EnvSpec, hidden_dim: int, hidden_layers: int, heads: int, layernorm: bool):
        super().__init__()
        in_dim = spec.obs_dim + spec.n_agents + spec.action_dim
        self.net = EnsembleMLP(in_dim, 1, hidden_dim, hidden_layers, heads, layernorm)

    def forward(self, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """[B, N, O], [B, N, A] -> [H, B, N]."""
        b, n, _ = obs.shape
        x = torch.cat([with_agent_ids(obs), actions], dim=-1).reshape(b * n, -1)
        return self.net(x).reshape(-1, b, n)
