"""The one Batch type. Shapes are written down here once and used by name everywhere else.

B  transitions in the batch (batch_sequences * sequence_length, flattened)
N  agents
O  observation size, padded to the largest agent's (agents may differ; the rest is zeros)
S  global state size
A  action size: continuous dimensions, or the number of discrete actions (actions one-hot)
H  critic ensemble heads
K  value groups: 1 for a joint value (cen, mix, vdn), N for decentralized critics (dec)
"""

from __future__ import annotations

from typing import NamedTuple

import torch


class Batch(NamedTuple):
    obs: torch.Tensor  # [B, N, O] float
    state: torch.Tensor  # [B, S] float
    actions: torch.Tensor  # [B, N, A] float (one-hot when discrete)
    legal: torch.Tensor  # [B, N, A] bool (all True for continuous actions)
    rewards: torch.Tensor  # [B, N] per-agent rewards
    done: torch.Tensor  # [B] float, 1 = terminated after this step (a time-limit end is 0)
    next_obs: torch.Tensor  # [B, N, O]
    next_state: torch.Tensor  # [B, S]
    next_actions: torch.Tensor  # [B, N, A] the dataset's next action (SARSA)
    next_legal: torch.Tensor  # [B, N, A] bool
    steps: torch.Tensor  # [B] float: steps a transition spans (1; an n-step target's k <= n, OfflineData.over_steps)
