"""Lin: OMIGA's linear, state-weighted decomposition (Wang et al. 2023; the authors' network.py),
Q_tot = sum_a w_a(s) Q^a(o^a, u^a) + b(s), with w = |MLP(s)| >= 0 (monotonic, so IGM holds) and
one hidden ReLU layer of `hypernet_hidden_dim` units (theirs: 64) shared by w and b. The same
weights mix per-agent state values into V_tot (`mix_local`), as OMIGA's targets need."""

from __future__ import annotations

import torch
from torch import nn

from recipe import decompose
from recipe.decompose.base import AgentUtilities, Decomposition
from recipe.envs.base import EnvSpec
from recipe.nets import Linear


class LinearMixer(nn.Module):
    def __init__(self, n_agents: int, state_dim: int, hidden_dim: int):
        super().__init__()
        self.hidden = nn.Sequential(Linear(state_dim, hidden_dim), nn.ReLU())
        self.w, self.b = Linear(hidden_dim, n_agents), Linear(hidden_dim, 1)

    def forward(self, state: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """[B, S] -> weights w(s) [B, N] >= 0 and bias b(s) [B, 1]."""
        h = self.hidden(state)
        return self.w(h).abs(), self.b(h)


class StateWeightedLinear(decompose.StateWeightedLinear, Decomposition):
    def __init__(self, spec: EnvSpec, hidden_dim: int, hidden_layers: int, heads: int, layernorm: bool, mixer_hidden_dim: int = 64):
        super().__init__(spec, hidden_dim, hidden_layers, heads, layernorm)
        self.utilities = AgentUtilities(spec, hidden_dim, hidden_layers, heads, layernorm)
        self.mixer = LinearMixer(spec.n_agents, spec.state_dim, mixer_hidden_dim)

    @classmethod
    def build(cls, cfg, spec: EnvSpec) -> StateWeightedLinear:
        return cls(spec, cfg.hidden_dim, cfg.hidden_layers, cfg.critic_heads, cfg.critic_layernorm, cfg.hypernet_hidden_dim)

    def q_values(self, obs, state, actions):
        q, w = self.local(obs, state, actions)
        return (q * w).sum(-1, keepdim=True) + self.mixer(state)[1]  # [H, B, 1]

    def local(self, obs, state, actions):
        q = self.utilities(obs, actions)  # [H, B, N]
        return q, self.mixer(state)[0].expand_as(q)

    def mix_local(self, values, state):
        w, b = self.mixer(state)
        return (values * w).sum(-1, keepdim=True) + b  # [B, 1]
