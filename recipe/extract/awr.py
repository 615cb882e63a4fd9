"""AWR: behaviour cloning weighted by exp(alpha * A), A = Q(s, u) - V(s) of the dataset action,
clipped at max_weight. Under the actor-side remedy (normalization actor or svn) A is standardised
over the batch (detached mean and std), as the paper's public code does: the weights no longer
depend on the value scale and alpha is a temperature on relative advantages. With
normalization=none, A is used raw (classic AWR)."""

from __future__ import annotations

import torch

from recipe import extract
from recipe.batch import Batch
from recipe.decompose.base import Decomposition
from recipe.extract.base import Extraction
from recipe.nets import Actor
from recipe.value.base import ValueLearning


def awr_weights(advantage: torch.Tensor, alpha: torch.Tensor, max_weight: float) -> torch.Tensor:
    return torch.exp(alpha * advantage).clamp(max=max_weight)


def awr_loss(
    batch: Batch,
    actor: Actor,
    target_critic: Decomposition,
    value: ValueLearning,
    data_q: torch.Tensor,
    alpha: torch.Tensor,
    normalization,
    max_weight: float,
) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """`data_q`: the target critic's Q of the dataset actions, min over heads [B, K] (shared with IQL's V loss)."""
    with torch.no_grad():
        advantage = normalization.advantage(data_q - value.baseline(batch, target_critic, actor))  # [B, K]
        weights = awr_weights(advantage, alpha, max_weight)  # [B, K]; K = 1 broadcasts over agents
    log_prob = actor.log_prob(batch.obs, batch.legal, batch.actions)  # [B, N]
    loss = -(weights * log_prob).mean()
    return loss, {
        "actor_loss": loss.detach(),
        "awr_weight_mean": weights.mean(),
        "awr_weight_max": weights.max(),
        "awr_weight_clipped": (weights >= max_weight).float().mean(),
    }


class AWR(extract.AWR, Extraction):
    uses_data_q = True

    def loss(self, agent, batch, data_q):
        return awr_loss(
            batch, agent.actor, agent.target_critic, agent.value, data_q, agent.alpha, agent.normalization, agent.cfg.awr_max_weight
        )
