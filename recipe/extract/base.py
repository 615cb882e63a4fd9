"""The policy-extraction interface: how the actor learns from the critic."""

from __future__ import annotations

from typing import ClassVar

import torch

from recipe.batch import Batch
from recipe.nets import Actor
from recipe.options import Option


class Extraction(Option):
    uses_data_q: ClassVar[bool] = False  # whether `loss` needs the target Q of the dataset actions

    @classmethod
    def build(cls, cfg) -> Extraction:
        """The option for a RunConfig (MAC-Flow reads its flow_steps)."""
        return cls()

    @classmethod
    def build_actor(cls, spec, hidden_dim: int, hidden_layers: int, seed: int = 0) -> torch.nn.Module:
        """The actor this extraction trains (MAC-Flow has its own): anything with `mode(obs, legal)`
        and `discrete`, which is all that evaluation, TD's next action and snapshots use."""
        return Actor(spec.obs_dim, spec.n_agents, spec.action_dim, spec.discrete, hidden_dim, hidden_layers)

    def loss(self, agent, batch: Batch, data_q: torch.Tensor | None) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """The actor's loss and metrics; it trains only the actor. `agent`: recipe.agent.Agent (its
        actor, critic, target critic, value learning, alpha, normalization and config). `data_q`:
        the target critic's Q of the dataset actions, min over heads [B, K] (when `uses_data_q`)."""
        raise NotImplementedError
