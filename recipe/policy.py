"""Saved behaviour policies: an actor's weights with what it takes to rebuild it. Small files,
loaded with weights_only=True (a policy file cannot run code)."""

from __future__ import annotations

import dataclasses
import hashlib
from pathlib import Path

import torch

from recipe.envs.base import EnvSpec
from recipe.nets import Actor


def save_policy(path: str | Path, actor: Actor, spec: EnvSpec, task: str, hidden_dim: int, hidden_layers: int, step: int) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().cpu() for k, v in actor.state_dict().items()}
    payload = {
        "actor": state,
        "spec": {**dataclasses.asdict(spec), "obs_dims": list(spec.obs_dims)},
        "task": task,
        "hidden_dim": hidden_dim,
        "hidden_layers": hidden_layers,
        "step": step,
    }
    tmp = path.with_suffix(".tmp")
    torch.save(payload, tmp)
    tmp.replace(path)
    return path


def load_policy(path: str | Path) -> tuple[Actor, dict]:
    payload = torch.load(path, weights_only=True, map_location="cpu")
    s = payload["spec"]
    spec = EnvSpec(**{**s, "obs_dims": tuple(s["obs_dims"])})
    actor = Actor(spec.obs_dim, spec.n_agents, spec.action_dim, spec.discrete, payload["hidden_dim"], payload["hidden_layers"])
    actor.load_state_dict(payload["actor"])
    meta = {k: v for k, v in payload.items() if k != "actor"}
    meta["spec"], meta["sha256"] = spec, hashlib.sha256(Path(path).read_bytes()).hexdigest()
    return actor.eval(), meta
