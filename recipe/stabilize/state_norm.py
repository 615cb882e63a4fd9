"""state_norm: the hypernetworks see the global state standardised per feature with the offline
dataset's mean and std (fixed before training, so the update stays a pure function). Raw
MA-MuJoCo states (velocities of order 10) start the mixer at a gain of 11-29, standardised ones
at 2-6 (docs/findings.md). An online run has no dataset to fit: its state stays raw."""

from __future__ import annotations

import torch

from recipe import stabilize
from recipe.stabilize.base import MixerStabilizer

MIN_STD = 1e-3  # a constant feature (a padded slot) is centred, not blown up


class StateNorm(stabilize.StateNorm, MixerStabilizer):
    def __init__(self, n_agents, state_dim, cfg=None):
        super().__init__(n_agents, state_dim, cfg)
        self.register_buffer("mean", torch.zeros(state_dim))
        self.register_buffer("std", torch.ones(state_dim))

    def fit(self, states):
        self.mean.copy_(states.mean(0))
        self.std.copy_(states.std(0).clamp_min(MIN_STD))

    def state(self, state):
        return (state - self.mean) / self.std
