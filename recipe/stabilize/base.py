"""The mixer-stabilizer interface: how the monotonic mixer reads the state and makes its
weights, and what it adds to the critic's loss. Each option overrides one hook; the defaults are
the QMIX mixer as the paper has it (raw state, |hypernetwork output| as weights, no penalty).

The mixer's gain, the sum over agents of dQ_tot/dQ^a, is what grows when Mix + TD diverges
(README, "Is SVN doing the work?"); MonotonicMixer computes it in closed form on every batch."""

from __future__ import annotations

import torch
from torch import nn

from recipe.options import Option


class MixerStabilizer(Option, nn.Module):
    def __init__(self, n_agents: int, state_dim: int, cfg=None):
        super().__init__()
        self.n_agents = n_agents

    def fit(self, states: torch.Tensor) -> None:
        """Statistics of the offline dataset's global states [T, S], before training (no-op here)."""

    def state(self, state: torch.Tensor) -> torch.Tensor:
        """The hypernetworks' input [B, S]."""
        return state

    def weights(self, w1: torch.Tensor, w2: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Raw hypernetwork outputs [B, N, E], [B, E] -> non-negative mixing weights (monotonicity)."""
        return w1.abs(), w2.abs()

    def penalty(self, gain: torch.Tensor) -> torch.Tensor:
        """Added to the critic's loss, from the gain [H, B]."""
        return gain.new_zeros(())
