"""TD: bootstrap from the current policy's mode at s' (min over target heads)."""

from __future__ import annotations

from recipe import value
from recipe.value.base import ValueLearning


class TD(value.TD, ValueLearning):
    def next_actions(self, batch, actor):
        """The action Q bootstraps from at s' [B, N, A]: the policy's mode."""
        return actor.mode(batch.next_obs, batch.next_legal)

    def next_value(self, batch, target_critic, actor):
        return target_critic(batch.next_obs, batch.next_state, self.next_actions(batch, actor)).min(0).values
