"""Saved behaviour policies: an actor's weights with what it takes to rebuild it. Small files,
loaded with weights_only=True (a policy file cannot run code)."""

from __future__ import annotations

import dataclasses
import hashlib
from pathlib import Path

import torch

from recipe.envs.base import EnvSpec
from recipe.options import EXTRACTIONS


def save_policy(
    path: str | Path,
    actor: torch.nn.Module,
    spec: EnvSpec,
    task: str,
    hidden_dim: int,
    hidden_layers: int,
    step: int,
    extraction: str = "brac",
) -> Path:
    """`extraction`: the option whose actor this is (it rebuilds the actor: MAC-Flow's differs)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    # cloned: a parameter is a view of its network's flat buffer (recipe.flat), which torch.save would write whole
    state = {k: v.detach().cpu().clone() if torch.is_tensor(v) else v for k, v in actor.state_dict().items()}  # MAC-Flow's: generator state
    payload = {
        "actor": state,
        "spec": {**dataclasses.asdict(spec), "obs_dims": list(spec.obs_dims)},
        "task": task,
        "hidden_dim": hidden_dim,
        "hidden_layers": hidden_layers,
        "step": step,
        "extraction": extraction,
    }
    tmp = path.with_suffix(".tmp")
    torch.save(payload, tmp)
    tmp.replace(path)
    return path


def load_policy(path: str | Path) -> tuple[torch.nn.Module, dict]:
    payload = torch.load(path, weights_only=True, map_location="cpu")
    s = payload["spec"]
    spec = EnvSpec(**{**s, "obs_dims": tuple(s["obs_dims"])})
    extraction = EXTRACTIONS[payload.get("extraction", "brac")]  # files before MAC-Flow: the Gaussian / softmax actor
    actor = extraction.build_actor(spec, payload["hidden_dim"], payload["hidden_layers"])
    actor.load_state_dict(payload["actor"])
    meta = {k: v for k, v in payload.items() if k != "actor"}
    meta["spec"], meta["sha256"] = spec, hashlib.sha256(Path(path).read_bytes()).hexdigest()
    return actor.eval(), meta
