"""Dec: independent critics Q^a(o^a, u^a), each trained on its own agent's reward; no Q_tot."""

from __future__ import annotations

import torch

from recipe import decompose
from recipe.decompose.base import AgentUtilities, Decomposition
from recipe.envs.base import EnvSpec
from recipe.nets import with_agent_ids


class Decentralized(decompose.Decentralized, Decomposition):
    def __init__(self, spec: EnvSpec, hidden_dim: int, hidden_layers: int, heads: int, layernorm: bool):
        super().__init__(spec, hidden_dim, hidden_layers, heads, layernorm)
        self.n_groups = spec.n_agents
        self.utilities = AgentUtilities(spec, hidden_dim, hidden_layers, heads, layernorm)

    def q_values(self, obs, state, actions):
        return self.utilities(obs, actions)  # [H, B, N]

    def local(self, obs, state, actions):
        q = self.utilities(obs, actions)
        return q, torch.ones_like(q)

    def mix_local(self, values, state):
        return values  # [B, N]: one group per agent

    def group_rewards(self, rewards):
        return rewards  # [B, N]: each agent learns from its own reward

    @property
    def value_input_dim(self) -> int:
        return self.spec.obs_dim + self.spec.n_agents

    def value_input(self, obs, state):
        return with_agent_ids(obs)  # [B, N, O + N]: V^a sees only its agent's observation
