"""A value learning written the natural, wrong way for a pack (tests/test_member_values.py): its
per-member param kept as a Python float, so a pack would train every member at member 0's value.
Beside it the same option written right, the value in a tensor buffer the pack stacks per member."""

from __future__ import annotations

import torch

from recipe.options import VALUE_LEARNING, Param
from recipe.value.td import TD


@VALUE_LEARNING.register
class PlainScaleTD(TD):
    name, order = "plain_scale_td", 20
    params = (Param("v_scale", 1.0, "Scale of the bootstrapped next value.", gt=0.0, tunable=True, per_member=True),)

    @classmethod
    def build(cls, cfg, critic):
        option = cls()
        option.v_scale = cfg.v_scale  # a Python float: the pack's template's, for every member
        return option

    def next_value(self, batch, target_critic, actor):
        return self.v_scale * super().next_value(batch, target_critic, actor)


@VALUE_LEARNING.register
class BufferScaleTD(PlainScaleTD):
    name, order = "buffer_scale_td", 21

    @classmethod
    def build(cls, cfg, critic):
        option = cls()
        option.register_buffer("v_scale", torch.tensor(float(cfg.v_scale)))  # stacked per member by the pack
        return option
