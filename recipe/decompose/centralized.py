"""Cen: one critic Q(s, u) on the global state and every agent's action."""

from __future__ import annotations

import torch

from recipe import decompose
from recipe.decompose.base import Decomposition
from recipe.envs.base import EnvSpec
from recipe.nets import EnsembleMLP


class Centralized(decompose.Centralized, Decomposition):
    def __init__(self, spec: EnvSpec, hidden_dim: int, hidden_layers: int, heads: int, layernorm: bool):
        super().__init__(spec, hidden_dim, hidden_layers, heads, layernorm)
        in_dim = spec.state_dim + spec.n_agents * spec.action_dim
        self.net = EnsembleMLP(in_dim, 1, hidden_dim, hidden_layers, heads, layernorm)

    def q_values(self, obs, state, actions):
        return self.net(torch.cat([state, actions.flatten(1)], dim=-1))  # [H, B, 1]
