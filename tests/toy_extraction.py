"""A third policy extraction, as a user would add one: plain behaviour cloning (the critic is
ignored). One file; importing it registers it."""

from __future__ import annotations

from recipe.extract.base import Extraction
from recipe.options import EXTRACTIONS


@EXTRACTIONS.register
class BehaviourCloning(Extraction):
    name, label, order = "bc", "BC", 5

    def loss(self, agent, batch, data_q):
        loss = -agent.actor.log_prob(batch.obs, batch.legal, batch.actions).mean()
        return loss, {"actor_loss": loss.detach()}
