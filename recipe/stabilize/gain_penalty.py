"""gain_penalty: the critic's loss gets mean(relu(gain - bound)^2), the squared excess of the
mixer's gain over `mixer_gain_bound` (0: the number of agents, VDN's gain). A loss term of its
own, it changes the direction of the mixer's gradient, which Adam's per-parameter scaling cannot
undo (a scalar on the whole loss it can). Below the bound the mixer is untouched."""

from __future__ import annotations

from recipe import stabilize
from recipe.stabilize.base import MixerStabilizer


class GainPenalty(stabilize.GainPenalty, MixerStabilizer):
    def __init__(self, n_agents, state_dim, cfg=None):
        super().__init__(n_agents, state_dim, cfg)
        self.bound = (cfg.mixer_gain_bound if cfg is not None else 0.0) or float(n_agents)

    def penalty(self, gain):
        return (gain - self.bound).clamp_min(0.0).pow(2).mean()
