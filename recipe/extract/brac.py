"""BRAC: maximise Q of the policy's action, gradient through the (frozen) critic and mixer,
plus alpha times behaviour cloning (squared error, or cross-entropy for discrete actions)."""

from __future__ import annotations

import torch

from recipe.batch import Batch
from recipe.decompose.base import Decomposition
from recipe.nets import Actor
from recipe.normalize import normalized_actor_q


def brac_loss(
    batch: Batch, actor: Actor, critic: Decomposition, alpha: torch.Tensor, normalize: bool
) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """The critic must be frozen by the caller, so this loss trains only the actor."""
    actions = actor.relaxed(batch.obs, batch.legal)  # [B, N, A]
    q = critic(batch.obs, batch.state, actions).min(0).values  # [B, K]
    q_term = normalized_actor_q(q) if normalize else q
    bc = actor.bc_loss(batch.obs, batch.legal, batch.actions).mean()
    loss = -q_term.mean() + alpha * bc
    return loss, {"actor_loss": loss.detach(), "actor_q": q.detach().mean(), "bc_loss": bc.detach()}
