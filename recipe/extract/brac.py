"""BRAC: maximise Q of the policy's action, gradient through the (frozen) critic and mixer,
plus alpha times behaviour cloning (squared error, or cross-entropy for discrete actions)."""

from __future__ import annotations

import torch

from recipe import extract
from recipe.batch import Batch
from recipe.decompose.base import Decomposition
from recipe.extract.base import Extraction
from recipe.nets import Actor, frozen_call


def brac_loss(
    batch: Batch, actor: Actor, critic: Decomposition, alpha: torch.Tensor, normalization
) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """Trains only the actor: the critic is called with detached parameters, so its gradient stops at
    the action. One actor forward pass serves both the Q term and behaviour cloning."""
    actions, bc_per_agent = actor.relaxed_and_bc(batch.obs, batch.legal, batch.actions)  # [B, N, A], [B, N]
    q = frozen_call(critic, batch.obs, batch.state, actions).min(0).values  # [B, K]
    q_term = normalization.actor_q(q)  # the actor-side remedy scales it; none leaves it raw
    bc = bc_per_agent.mean()
    loss = -q_term.mean() + alpha * bc
    return loss, {"actor_loss": loss.detach(), "actor_q": q.detach().mean(), "bc_loss": bc.detach()}


class BRAC(extract.BRAC, Extraction):
    def loss(self, agent, batch, data_q):
        return brac_loss(batch, agent.actor, agent.critic, agent.alpha, agent.normalization)
