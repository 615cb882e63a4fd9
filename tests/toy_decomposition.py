"""A fifth decomposition, as a user would add one: VDN with a learned positive weight per agent,
Q_tot = sum_a exp(w_a) Q^a. One file; importing it registers it."""

from __future__ import annotations

import torch
from torch import nn

from recipe.decompose.base import AgentUtilities, Decomposition
from recipe.options import DECOMPOSITIONS


@DECOMPOSITIONS.register
class WeightedVDN(Decomposition):
    name, label, colour, order = "wvdn", "wVDN", "#8E44AD", 4

    def __init__(self, spec, hidden_dim, hidden_layers, heads, layernorm):
        super().__init__(spec, hidden_dim, hidden_layers, heads, layernorm)
        self.utilities = AgentUtilities(spec, hidden_dim, hidden_layers, heads, layernorm)
        self.log_weights = nn.Parameter(torch.zeros(spec.n_agents))

    def q_values(self, obs, state, actions):
        return (self.utilities(obs, actions) * self.log_weights.exp()).sum(-1, keepdim=True)  # [H, B, 1]
