"""OMIGA's policy extraction: each agent's behaviour cloning weighted by exp(z_a), the exponent of
OMIGA's local value loss (recipe/value/omiga.py) through the current V^a, detached: the closed form
pi_a proportional to mu_a exp(w_a (Q^a - V^a) / alpha). Raw weights as in the authors' code (no
batch normalisation; the clip of z at 10 caps them at e^10). Needs value_learning=omiga."""

from __future__ import annotations

import torch

from recipe import extract
from recipe.extract.base import Extraction


class OMIGAPolicy(extract.OMIGAPolicy, Extraction):
    def loss(self, agent, batch, data_q):
        with torch.no_grad():
            z, _, _ = agent.value.exponent(batch, agent.target_critic)
            weights = z.exp()  # [B, N]
        log_prob = agent.actor.log_prob(batch.obs, batch.legal, batch.actions)  # [B, N]
        loss = -(weights * log_prob).mean()
        return loss, {"actor_loss": loss.detach(), "omiga_weight_mean": weights.mean(), "omiga_weight_max": weights.max()}
