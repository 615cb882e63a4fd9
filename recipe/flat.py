"""Flat parameter buffers: each network's trainable parameters live as views of one [K, P] buffer
(K members of a pack; 1 for a run alone) and their gradients as views of a second one, each
member's row P padded to a multiple of ALIGN floats.

Why: the fused Adam kernel rounds its vectorised body and its scalar tail differently (measured:
a 2-element tensor stepped alone and as 4 stacked rows parts in the last bit within a few hundred
steps), so a tensor's last elements came out differently depending on how many members were
stacked with it, and a packed member drifted from its run alone. With every row a multiple of
the widest vector, every element goes through the vector body whatever K is. One buffer per
network also makes Adam one kernel per network rather than one per tensor, and the gradient norm
and clipping one reduction and one product per network.

A run alone and a pack run this same code (K = 1 for the run alone), so their arithmetic is the
same operation for operation: tests/test_packed.py trains both side by side and compares rows.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import torch

# A pack's [K, ...] parameter is a strided view of its [K, P] buffer (rows P apart), and so is its
# gradient: autograd accumulates into it in place, and warns that the layout is not the dense one.
warnings.filterwarnings("ignore", message="grad and param do not obey the gradient layout contract")

ALIGN = 64  # floats per row multiple: AVX-512's 16-float vector, unrolled 4x, with room to spare


@dataclass
class Flat:
    """One network's parameters: `params` [K, P] (what the optimizer steps) and `grads` [K, P]
    (params.grad, accumulated into in place by autograd), `tensors` the views as the network uses
    them, `sizes` their elements per member, in order."""

    name: str
    params: torch.Tensor
    grads: torch.Tensor
    tensors: list[torch.Tensor]
    sizes: list[int]


def flatten(name: str, tensors: list[torch.Tensor], stacked: bool) -> Flat:
    """Move `tensors` (a run alone's parameters, or a pack's stacked [K, ...] leaves) into one
    buffer: each tensor's .data becomes a view of it, and its .grad a view of the gradient buffer,
    so the network, the agents' views and autograd all read and write the buffers."""
    k = tensors[0].shape[0] if stacked else 1
    sizes = [t[0].numel() if stacked else t.numel() for t in tensors]
    width = -(-sum(sizes) // ALIGN) * ALIGN
    params = tensors[0].new_zeros(k, width)
    grads = torch.zeros_like(params)
    offset = 0
    for t, n in zip(tensors, sizes, strict=True):
        shape = t.shape[1:] if stacked else t.shape
        with torch.no_grad():
            params[:, offset : offset + n].copy_(t.detach().reshape(k, n))
        t.data = _view(params, offset, n, shape, stacked)
        t.grad = _view(grads, offset, n, shape, stacked)
        offset += n
    params.grad = grads
    return Flat(name, params, grads, list(tensors), sizes)


def _view(buf: torch.Tensor, offset: int, n: int, shape: torch.Size, stacked: bool) -> torch.Tensor:
    return buf[:, offset : offset + n].view(buf.shape[0], *shape) if stacked else buf[0, offset : offset + n].view(shape)


def convert_state(saved: dict, flats: list[Flat], order: list[torch.Tensor]) -> dict:
    """An optimizer state_dict of the per-tensor layout (checkpoints written before flat buffers:
    one entry per trainable tensor in `order`) in the flat layout; one of the flat layout as it is."""
    groups = saved["param_groups"]
    flat_layout = all(
        int(j) < len(flats) and all(v.shape == flats[int(j)].params.shape for k, v in entry.items() if k != "step")
        for j, entry in saved["state"].items()
    )
    if flat_layout:
        return saved
    index = {id(t): i for i, t in enumerate(order)}
    state = {}
    for j, flat in enumerate(flats):
        entry: dict = {}
        offset = 0
        for t, n in zip(flat.tensors, flat.sizes, strict=True):
            old = saved["state"].get(index[id(t)])
            if old:
                for key, value in old.items():
                    if key == "step":
                        entry["step"] = value.clone()
                        continue
                    buf = entry.setdefault(key, torch.zeros_like(flat.params))
                    buf[:, offset : offset + n] = value.reshape(buf.shape[0], n)
            offset += n
        if entry:
            entry.setdefault("step", torch.zeros((), dtype=torch.float32))
            for key in ("exp_avg", "exp_avg_sq"):
                entry.setdefault(key, torch.zeros_like(flat.params))
        state[j] = entry
    first = {k: v for k, v in groups[0].items() if k != "params"}
    return {"state": state, "param_groups": [{**first, "params": list(range(len(flats)))}]}
