"""Scale-invariant value normalization (SVN) and the actor-side remedy (paper, Sec. 4.3-4.4).

SVN divides the TD loss by the squared, detached mean absolute deviation of the current Q batch
(statistics of min over heads, as in the paper's Listing 1). The centring in the listing cancels
in Q_hat - y_hat, so the loss is ((Q - y) / sigma)^2: the same minimiser, the gradient of plain TD
divided by sigma^2. Each head regresses to the target (the listing trains min(Q1, Q2) only,
which would leave the larger head untrained on that sample).

The actor-side remedy divides BRAC's Q term by its detached batch mean |Q|, after centring it
on its detached batch mean, so the policy gradient no longer grows with the value scale (AWR's
form of it, a standardised advantage, is in extract/awr.py). Normalization `svn` applies both;
`actor` the remedy only; `none` neither.
"""

from __future__ import annotations

import torch

EPS = 1e-6


def svn_scale(q: torch.Tensor) -> torch.Tensor:
    """Detached MAD of min-over-heads Q per group: [H, B, K] -> [K]."""
    q_min = q.detach().min(0).values  # [B, K]
    return (q_min - q_min.mean(0)).abs().mean(0) + EPS


def td_loss(q: torch.Tensor, target: torch.Tensor, svn: bool) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """Q [H, B, K] regressed on the target [B, K]; returns the loss that is optimised and metrics."""
    per_group = (q - target).pow(2).mean(1).sum(0)  # [K]: each head's MSE, summed over heads
    scale = svn_scale(q)
    raw = per_group.mean()
    normalized = (per_group / scale.pow(2)).mean()
    q_min = q.detach().min(0).values
    metrics = {
        "td_loss_raw": raw.detach(),
        "td_loss_norm": normalized.detach(),
        "svn_scale": scale.mean(),
        "q_tot_mean": q_min.mean(),
        "q_tot_abs_max": q_min.abs().max(),
    }
    return (normalized if svn else raw), metrics


def actor_q_scale(q: torch.Tensor) -> torch.Tensor:
    """Detached batch mean |Q| per group: [B, K] -> [K]."""
    return q.detach().abs().mean(0) + EPS


def normalized_actor_q(q: torch.Tensor) -> torch.Tensor:
    """The paper's actor equation: (Q - sg(E[Q])) / sg(E|Q|), per group, [B, K] -> [B, K]."""
    return (q - q.detach().mean(0)) / actor_q_scale(q)
