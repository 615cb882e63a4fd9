"""Value learning: what Q regresses to. All options share the one Bellman target below and differ
only in the value of the next state they bootstrap from."""

from __future__ import annotations

import torch
from torch import nn

from recipe.batch import Batch
from recipe.decompose.base import Decomposition
from recipe.nets import Actor
from recipe.options import Option


def bellman_target(reward: torch.Tensor, done: torch.Tensor, next_value: torch.Tensor, discount: float) -> torch.Tensor:
    """y = r + gamma * (1 - done) * V(s'); [B, K], [B], [B, K] -> [B, K]. done is termination only:
    a time-limit end is not done (datasets without its next observation do not sample it)."""
    return reward + discount * (1.0 - done).unsqueeze(-1) * next_value


class ValueLearning(Option, nn.Module):
    """Subclasses say which next-state value Q bootstraps from; IQL also learns a V of its own."""

    uses_data_q = False  # whether `loss` needs the target Q of the dataset actions
    max_grad_norm = 0.0  # each network's gradient clipped to this norm in an update (0: not clipped)

    @classmethod
    def prepare(cls, data, cfg):
        """The offline data as this option's targets read it (an n-step target: OfflineData.over_steps)."""
        return data

    def target(self, reward: torch.Tensor, batch: Batch, next_value: torch.Tensor, discount: float) -> torch.Tensor:
        """What Q regresses to, [B, K]: the one-step Bellman target from the next state's value."""
        return bellman_target(reward, batch.done, next_value, discount)

    @classmethod
    def build(cls, cfg, critic: Decomposition) -> ValueLearning:
        """The option for a RunConfig (IQL's V is shaped by the critic's value input)."""
        return cls()

    def next_value(self, batch: Batch, target_critic: Decomposition, actor: Actor) -> torch.Tensor:
        """Value of s' [B, K], computed without gradients."""
        raise NotImplementedError

    def loss(self, batch: Batch, data_q: torch.Tensor | None, target_critic: Decomposition) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """This option's own loss (IQL's expectile V, OMIGA's local V); nothing for TD and SARSA.
        `data_q`: the target critic's Q of the dataset actions, min over heads [B, K] (computed once
        per update, see Agent)."""
        return torch.zeros((), device=batch.obs.device), {}

    def target_pairs(self) -> tuple[list[torch.Tensor], list[torch.Tensor]]:
        """(target, online) parameters of a network of its own that has a Polyak target (OMIGA's V)."""
        return [], []

    def baseline(self, batch: Batch, target_critic: Decomposition, actor: Actor) -> torch.Tensor:
        """State value for AWR's advantage [B, K]: Q(s, pi(s)) with the policy's mode."""
        return target_critic(batch.obs, batch.state, actor.mode(batch.obs, batch.legal)).min(0).values
