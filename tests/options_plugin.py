"""Options from outside the package, added as a user adds them: this one file, registered by naming
it in $RECIPE_OPTIONS (tests/test_option_params.py). A value learning with a tunable parameter of
its own, and an extraction that reads no alpha."""

from __future__ import annotations

import torch

from recipe.extract.base import Extraction
from recipe.options import EXTRACTIONS, VALUE_LEARNING, Param
from recipe.value.iql import IQL


@VALUE_LEARNING.register
class QuantileIQL(IQL):
    """IQL whose V regresses to a quantile of the dataset actions' Q (asymmetric L1), not an expectile."""

    name, label, colour, order = "qiql", "Quantile IQL", "#2CA02C", 9
    params = (Param("quantile", 0.7, "Quantile of the dataset actions' Q that V regresses to.", gt=0, lt=1, tunable=True, per_member=True),)
    compared_with = ("iql",)

    @classmethod
    def build(cls, cfg, critic):
        return cls(critic, cfg.quantile, cfg.hidden_dim, cfg.hidden_layers, cfg.critic_layernorm)  # held in IQL's tensor

    def loss(self, batch, data_q, target_critic):
        v = self.value(batch.obs, batch.state)
        diff = data_q - v
        loss = (torch.where(diff < 0, 1.0 - self.expectile, self.expectile) * diff.abs()).mean()
        return loss, {"v_loss": loss.detach(), "v_mean": v.detach().mean()}


@EXTRACTIONS.register
class BehaviourCloning(Extraction):
    """Plain behaviour cloning: the critic never reaches the actor, and no alpha is read."""

    name, label, order = "bc", "BC", 9

    def loss(self, agent, batch, data_q):
        loss = -agent.actor.log_prob(batch.obs, batch.legal, batch.actions).mean()
        return loss, {"actor_loss": loss.detach()}
