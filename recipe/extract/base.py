"""The policy-extraction interface: how the actor learns from the critic."""

from __future__ import annotations

from typing import ClassVar

import torch

from recipe.batch import Batch
from recipe.options import Option


class Extraction(Option):
    uses_data_q: ClassVar[bool] = False  # whether `loss` needs the target Q of the dataset actions

    def loss(self, agent, batch: Batch, data_q: torch.Tensor | None) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """The actor's loss and metrics; it trains only the actor. `agent`: recipe.agent.Agent (its
        actor, critic, target critic, value learning, alpha, normalization and config). `data_q`:
        the target critic's Q of the dataset actions, min over heads [B, K] (when `uses_data_q`)."""
        raise NotImplementedError
