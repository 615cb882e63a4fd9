"""The agent's optimizer: one Adam over every trainable parameter (the paper's; each network's
parameters one flat buffer, recipe.flat), or, with
`critic_optimizer=sgd`, SGD with momentum for the critic (its utilities and the mixer) beside Adam
for the rest. Adam divides each parameter's step by a running estimate of its own gradient's scale,
so a scalar on the critic's loss that moves slower than that estimate (about 1 / (1 - beta2) =
1,000 updates) cancels; under SGD the step is proportional to the gradient, and SVN's division of
the TD loss by sigma^2 reaches the parameters."""

from __future__ import annotations

from collections import ChainMap

import torch

from recipe.flat import Flat, convert_state, per_tensor_state


class Optimizers:
    """Several torch optimizers stepped as one: what Updates, GraphedUpdate and checkpoints use
    of an optimizer (zero_grad, step, param_groups, state, state_dict, load_state_dict)."""

    def __init__(self, parts: list[torch.optim.Optimizer]):
        self.parts = parts

    @property
    def param_groups(self) -> list[dict]:
        return [group for part in self.parts for group in part.param_groups]

    @property
    def state(self) -> ChainMap:
        return ChainMap(*(part.state for part in self.parts))

    def zero_grad(self, set_to_none: bool = True) -> None:
        for part in self.parts:
            part.zero_grad(set_to_none=set_to_none)

    def step(self) -> None:
        for part in self.parts:
            part.step()

    def state_dict(self) -> dict:
        return {"parts": [part.state_dict() for part in self.parts]}

    def load_state_dict(self, state: dict) -> None:
        for part, saved in zip(self.parts, state["parts"], strict=True):
            part.load_state_dict(saved)


def build_optimizer(cfg, flats: list[Flat]) -> torch.optim.Optimizer | Optimizers:
    """Adam over every network's flat buffer (recipe.flat), or SGD on the critic's at critic_lr
    (0: lr) with critic_momentum, and Adam on the others'."""
    if cfg.critic_optimizer == "adam":
        return torch.optim.Adam([f.params for f in flats], lr=cfg.lr, fused=True)
    sgd = torch.optim.SGD([f.params for f in flats if f.name == "critic"], lr=cfg.critic_lr or cfg.lr, momentum=cfg.critic_momentum)
    return Optimizers([sgd, torch.optim.Adam([f.params for f in flats if f.name != "critic"], lr=cfg.lr, fused=True)])


def _parts(optimizer, flats: list[Flat], order: list[torch.Tensor]):
    """Each torch optimizer of `optimizer` with its flats and the tensors of `order` they hold."""
    for part in optimizer.parts if isinstance(optimizer, Optimizers) else [optimizer]:
        mine = [f for f in flats if any(f.params is p for g in part.param_groups for p in g["params"])]
        owned = {id(t) for f in mine for t in f.tensors}
        yield part, mine, [t for t in order if id(t) in owned]


def optimizer_state(optimizer: torch.optim.Optimizer | Optimizers, flats: list[Flat], order: list[torch.Tensor]) -> dict:
    """The optimizer's state for a checkpoint, per tensor of `order` (recipe.flat.per_tensor_state)."""
    parts = [per_tensor_state(part.state_dict(), mine, tensors) for part, mine, tensors in _parts(optimizer, flats, order)]
    return {"parts": parts} if isinstance(optimizer, Optimizers) else parts[0]


def load_optimizer_state(optimizer: torch.optim.Optimizer | Optimizers, saved: dict, flats: list[Flat], order: list[torch.Tensor]) -> None:
    """Load a checkpoint's per-tensor optimizer state (`optimizer_state`'s, or a torch optimizer's
    over the tensors of `order`, as checkpoints before recipe.flat were written) into the flats."""
    states = saved["parts"] if isinstance(optimizer, Optimizers) else [saved]
    for (part, mine, tensors), state in zip(_parts(optimizer, flats, order), states, strict=True):
        part.load_state_dict(convert_state(state, mine, tensors))
