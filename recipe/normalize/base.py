"""The normalization interface: hooks that the critic's loss and the extractions call, so a remedy
for the value scale is one file here and no extraction changes. The two remedies of the paper are
flags the default hooks read (the maths is in scale.py): SVN on the critic's TD loss, and the
actor-side remedy (BRAC's Q term scaled, AWR's advantage standardised)."""

from __future__ import annotations

from typing import ClassVar

import torch

from recipe.normalize.scale import EPS, normalized_actor_q, td_loss
from recipe.options import Option


class Normalization(Option):
    svn: ClassVar[bool] = False  # SVN: the TD loss divided by the detached spread of Q_tot
    actor: ClassVar[bool] = False  # the actor-side remedy: BRAC's Q term scaled, AWR's advantage standardised

    @classmethod
    def critic_loss(cls, q: torch.Tensor, target: torch.Tensor) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """The critic's TD loss: Q [H, B, K] regressed on the target [B, K]; the loss optimised, and metrics."""
        return td_loss(q, target, cls.svn)

    @classmethod
    def actor_q(cls, q: torch.Tensor) -> torch.Tensor:
        """The Q term an actor maximises (BRAC), from the critic's Q of its actions [B, K]."""
        return normalized_actor_q(q) if cls.actor else q

    @classmethod
    def advantage(cls, advantage: torch.Tensor) -> torch.Tensor:
        """The advantage an actor is weighted by (AWR), [B, K], detached: standardised over the batch by the remedy."""
        return (advantage - advantage.mean(0)) / (advantage.std(0) + EPS) if cls.actor else advantage
