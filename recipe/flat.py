"""Flat parameter buffers: each network's trainable parameters live as views of one flat buffer
(a pack's stacked [K, ...] tensors, or a run alone's own) and their gradients as views of a second
one, the buffer's length padded to a multiple of ALIGN floats.

Why: the fused Adam kernel rounds its vectorised body and its scalar tail differently (measured:
a 2-element tensor stepped alone and as 4 stacked rows parts in the last bit within a few hundred
steps), so a tensor's last elements came out differently depending on how many members were
stacked with it, and a packed member drifted from its run alone. In a buffer whose length is a
multiple of the widest vector there is no tail: every element goes through the vector body,
whatever K is. One buffer per network also makes Adam one kernel per network, not one per tensor.

Each tensor is one contiguous block of the buffer (a pack's [K, ...] tensor stays dense, so the
batched kernels read it as before). Checkpoints keep the optimizer state per tensor, as before
this module (`per_tensor_state`, `convert_state`), so checkpoints written before it still load
and a pack's checkpoint still splits by member.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

ALIGN = 64  # a buffer's length is a multiple of this many floats: AVX-512's 16-float vector, unrolled 4x


@dataclass
class Flat:
    """One network's parameters: `params` (what the optimizer steps) and `grads` (params.grad,
    accumulated into in place by autograd), flat; `tensors` the views as the network uses them, in order."""

    name: str
    params: torch.Tensor
    grads: torch.Tensor
    tensors: list[torch.Tensor]

    def blocks(self, buffer: torch.Tensor) -> list[torch.Tensor]:
        """`buffer` (one of the flat layout's, e.g. an Adam state) cut into the tensors' shapes."""
        out, offset = [], 0
        for t in self.tensors:
            out.append(buffer[offset : offset + t.numel()].view(t.shape))
            offset += t.numel()
        return out


def flatten(name: str, tensors: list[torch.Tensor]) -> Flat:
    """Move `tensors` into one buffer: each tensor's .data becomes a view of it, and its .grad a
    view of the gradient buffer, so the network, a pack's agent views and autograd all read and
    write the buffers."""
    params = tensors[0].new_zeros(-(-sum(t.numel() for t in tensors) // ALIGN) * ALIGN)
    grads = torch.zeros_like(params)
    flat = Flat(name, params, grads, list(tensors))
    with torch.no_grad():
        for t, p, g in zip(tensors, flat.blocks(params), flat.blocks(grads), strict=True):
            p.copy_(t.detach())
            t.data, t.grad = p, g
    params.grad = grads
    return flat


def per_tensor_state(state: dict, flats: list[Flat], order: list[torch.Tensor]) -> dict:
    """A torch optimizer's state_dict over `flats` in the per-tensor layout: one entry per tensor
    of `order` (its index there), each state buffer in the tensor's shape."""
    index = {id(t): i for i, t in enumerate(order)}
    entries = {}
    for j, flat in enumerate(flats):
        saved = state["state"].get(j)
        if not saved:
            continue
        cut = {k: v if k == "step" else flat.blocks(v) for k, v in saved.items()}
        for m, t in enumerate(flat.tensors):
            entries[index[id(t)]] = {k: v.clone() if k == "step" else v[m].clone() for k, v in cut.items()}
    group = {k: v for k, v in state["param_groups"][0].items() if k != "params"}
    return {"state": entries, "param_groups": [{**group, "params": list(range(len(order)))}]}


def convert_state(saved: dict, flats: list[Flat], order: list[torch.Tensor]) -> dict:
    """A per-tensor optimizer state (`order`: the tensors it indexes) in the flat layout of `flats`."""
    index = {id(t): i for i, t in enumerate(order)}
    state = {}
    for j, flat in enumerate(flats):
        olds = [saved["state"].get(index[id(t)]) or {} for t in flat.tensors]
        entry: dict = {}
        for old in olds:
            for key, value in old.items():
                if key == "step":
                    entry["step"] = value.clone()
                elif key not in entry:
                    entry[key] = torch.zeros_like(flat.params)  # a tensor without state (no gradient yet) keeps zeros
        for key in [k for k in entry if k != "step"]:
            for old, block in zip(olds, flat.blocks(entry[key]), strict=True):
                if key in old:
                    block.copy_(old[key].reshape(block.shape))
        state[j] = entry
    group = {k: v for k, v in saved["param_groups"][0].items() if k != "params"}
    return {"state": state, "param_groups": [{**group, "params": list(range(len(flats)))}]}
