"""Options from outside the package, added as a user adds them: this one file, registered by naming
it in $RECIPE_OPTIONS (tests/test_option_params.py). A value learning with a tunable parameter of
its own, an extraction that reads no alpha, and a value-scale remedy of its own (no extraction
changes for it: they call its hooks)."""

from __future__ import annotations

import torch

from recipe.normalize.base import Normalization
from recipe.normalize.scale import EPS, td_loss
from recipe.options import NORMALIZATIONS, VALUE_LEARNING, Param
from recipe.value.iql import IQL
from recipe.value.td import TD
from tests import toy_extraction  # noqa: F401 (its `bc`: an extraction that reads no alpha, registered by the import)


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


@NORMALIZATIONS.register
class TargetScale(Normalization):
    """The TD loss over the detached mean square of its target; the actor's Q and advantage over
    their detached batch std."""

    name, label, colour, order = "target_scale", "target-scale remedy", "#17BECF", 9

    @classmethod
    def critic_loss(cls, q, target):
        loss, metrics = td_loss(q, target, svn=False)
        return loss / target.detach().pow(2).mean().clamp_min(EPS), {**metrics, "target_scale": target.detach().pow(2).mean()}

    @classmethod
    def actor_q(cls, q):
        return q / (q.detach().std(0) + EPS)

    @classmethod
    def advantage(cls, advantage):
        return advantage / (advantage.std(0) + EPS)


@VALUE_LEARNING.register
class NStepTD(TD):
    """TD over n steps: the dataset's rewards of up to n steps of the episode, then the policy's
    action's value where they end (the data's over_steps view carries each transition's k)."""

    name, label, order = "td_nstep", "n-step TD", 9
    params = (Param("n_steps", 3, "Steps an n-step TD target spans before it bootstraps.", ge=1, tunable=True),)  # one data view a pack
    compared_with = ("td",)

    @classmethod
    def incompatible(cls, cfg) -> str:
        return "" if cfg.mode == "offline" else f"n-step targets read the dataset's episodes: mode=offline only (got '{cfg.mode}')"

    @classmethod
    def prepare(cls, data, cfg):
        return data.over_steps(cfg.n_steps, cfg.discount)

    def target(self, reward, batch, next_value, discount):
        return reward + (discount**batch.steps * (1.0 - batch.done)).unsqueeze(-1) * next_value
