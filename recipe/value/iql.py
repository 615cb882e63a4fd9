"""IQL: an expectile state value V regresses to the target Q of dataset actions; Q bootstraps
from V(s'). As in Kostrikov et al., the online V (detached) is the target; V has no target copy
of its own because it already regresses on the target critic."""

from __future__ import annotations

import torch

from recipe import value
from recipe.decompose.base import Decomposition
from recipe.nets import EnsembleMLP
from recipe.value.base import ValueLearning


def expectile_loss(diff: torch.Tensor, expectile: float | torch.Tensor) -> torch.Tensor:
    """Asymmetric L2: |tau - 1(diff < 0)| * diff^2, with diff = Q - V."""
    weight = torch.where(diff < 0, 1.0 - expectile, expectile)
    return weight * diff.pow(2)


class IQL(value.IQL, ValueLearning):
    @classmethod
    def build(cls, cfg, critic: Decomposition) -> IQL:
        return cls(critic, cfg.expectile, cfg.hidden_dim, cfg.hidden_layers, cfg.critic_layernorm)

    def __init__(self, critic: Decomposition, expectile: float, hidden_dim: int, hidden_layers: int, layernorm: bool):
        super().__init__()
        # A tensor, not a Python float: a compiled update need not be rebuilt per expectile value, and
        # packed runs stack one expectile per member.
        self.register_buffer("expectile", torch.tensor(float(expectile)))
        self.value_input = critic.value_input
        self.v_net = EnsembleMLP(critic.value_input_dim, 1, hidden_dim, hidden_layers, heads=1, layernorm=layernorm)

    def value(self, obs: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        x = self.value_input(obs, state)  # [B, K, D]
        b, k, d = x.shape
        return self.v_net(x.reshape(b * k, d)).reshape(b, k)

    def next_value(self, batch, target_critic, actor):
        return self.value(batch.next_obs, batch.next_state)

    uses_data_q = True

    def loss(self, batch, data_q, target_critic):
        v = self.value(batch.obs, batch.state)
        loss = expectile_loss(data_q - v, self.expectile).mean()  # data_q: target Q of the dataset actions [B, K]
        return loss, {"v_loss": loss.detach(), "v_mean": v.detach().mean()}

    def baseline(self, batch, target_critic, actor):
        return self.value(batch.obs, batch.state)
