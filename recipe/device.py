"""Where a device name becomes a device (the design axes' names become objects through their
registries, recipe/options.py)."""

from __future__ import annotations

import torch


def synchronize(device: torch.device) -> None:
    """Wait for a GPU's queued kernels (a timing must not stop before they run); nothing on a CPU."""
    if device.type == "cuda":
        torch.cuda.synchronize()


def resolve_device(name: str) -> torch.device:
    match name:
        case "auto":
            return torch.device("cuda" if torch.cuda.is_available() else "cpu")
        case "cuda":
            if not torch.cuda.is_available():
                raise ValueError("device: 'cuda' was asked for but torch sees no CUDA device; use device=cpu or auto")
            return torch.device("cuda")
        case "cpu":
            return torch.device("cpu")
        case _:
            raise ValueError(f"device: '{name}' is not one of cpu, cuda, auto")
