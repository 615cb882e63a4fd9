"""SARSA: bootstrap from the dataset's own next action (no policy in the target)."""

from __future__ import annotations

from recipe.options import VALUE_LEARNING
from recipe.value.base import ValueLearning


@VALUE_LEARNING.register
class SARSA(ValueLearning):
    name, label, colour, order = "sarsa", "SARSA", "#7570B3", 1

    def next_value(self, batch, target_critic, actor):
        return target_critic(batch.next_obs, batch.next_state, batch.next_actions).min(0).values
