"""VDN: Q_tot = sum over agents of Q^a(o^a, u^a)."""

from __future__ import annotations

import torch

from recipe import decompose
from recipe.decompose.base import AgentUtilities, Decomposition
from recipe.envs.base import EnvSpec


class VDN(decompose.VDN, Decomposition):
    def __init__(self, spec: EnvSpec, hidden_dim: int, hidden_layers: int, heads: int, layernorm: bool):
        super().__init__(spec, hidden_dim, hidden_layers, heads, layernorm)
        self.utilities = AgentUtilities(spec, hidden_dim, hidden_layers, heads, layernorm)

    def q_values(self, obs, state, actions):
        return self.utilities(obs, actions).sum(-1, keepdim=True)  # [H, B, 1]

    def local(self, obs, state, actions):
        q = self.utilities(obs, actions)
        return q, torch.ones_like(q)

    def mix_local(self, values, state):
        return values.sum(-1, keepdim=True)
