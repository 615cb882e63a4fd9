"""SARSA: bootstrap from the dataset's own next action (no policy in the target)."""

from __future__ import annotations

from recipe import value
from recipe.value.base import ValueLearning


class SARSA(value.SARSA, ValueLearning):
    def next_value(self, batch, target_critic, actor):
        return target_critic(batch.next_obs, batch.next_state, batch.next_actions).min(0).values
