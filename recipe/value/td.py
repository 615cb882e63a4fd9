"""TD: bootstrap from the current policy's mode at s' (min over target heads)."""

from __future__ import annotations

from recipe.value.base import ValueLearning


class TD(ValueLearning):
    def next_value(self, batch, target_critic, actor):
        next_actions = actor.mode(batch.next_obs, batch.next_legal)
        return target_critic(batch.next_obs, batch.next_state, next_actions).min(0).values
