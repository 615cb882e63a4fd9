"""Replay buffer of online training: a ring of transitions on the training device, sampled like
the offline data (windows of consecutive transitions). Next observations are stored with each
transition, so time-limit ends bootstrap from the real final observation."""

from __future__ import annotations

import numpy as np
import torch

from recipe.batch import Batch
from recipe.envs.base import EnvSpec, TimeStep

FIELDS = ("obs", "state", "actions", "legal", "rewards", "done", "next_obs", "next_state", "next_actions", "next_legal")


class ReplayBuffer:
    def __init__(self, spec: EnvSpec, capacity: int, device: torch.device):
        n, o, a, s = spec.n_agents, spec.obs_dim, spec.action_dim, spec.state_dim
        shapes = {
            "obs": (n, o),
            "state": (s,),
            "actions": (n, a),
            "legal": (n, a),
            "rewards": (n,),
            "done": (),
            "next_obs": (n, o),
            "next_state": (s,),
            "next_actions": (n, a),
            "next_legal": (n, a),
        }
        self.data = {
            k: torch.zeros((capacity, *shape), dtype=torch.bool if "legal" in k else torch.float32, device=device)
            for k, shape in shapes.items()
        }
        self.capacity, self.size, self.cursor = capacity, 0, 0
        self._pending: int | None = None  # row whose next_actions arrive with the next action

    def add(self, ts: TimeStep, actions: np.ndarray, nxt: TimeStep) -> None:
        """One transition; `actions` [N, A] (one-hot when discrete)."""
        i = self.cursor
        row = {
            "obs": ts.obs,
            "state": ts.state,
            "actions": actions,
            "legal": ts.legal,
            "rewards": nxt.rewards,
            "done": float(nxt.terminated),
            "next_obs": nxt.obs,
            "next_state": nxt.state,
            "next_legal": nxt.legal,
        }
        for key, value in row.items():
            self.data[key][i] = torch.as_tensor(value)
        if self._pending is not None:
            self.data["next_actions"][self._pending] = self.data["actions"][i]
        # SARSA's next action is the one taken next; an episode's last step has none (bootstrapped
        # only after truncation, where the caller fills it with the policy's action).
        self._pending = None if nxt.last else i
        self.cursor = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def set_last_next_actions(self, actions: np.ndarray) -> None:
        self.data["next_actions"][(self.cursor - 1) % self.capacity] = torch.as_tensor(actions)

    def __len__(self) -> int:
        return self.size

    def sample(self, sequences: int, length: int, generator: torch.Generator) -> Batch:
        device = self.data["obs"].device
        starts = torch.randint(self.size, (sequences, 1), generator=generator, device=device)
        idx = ((starts + torch.arange(length, device=device)) % self.size).reshape(-1)
        return Batch(**{k: self.data[k][idx] for k in FIELDS}, steps=self.data["done"].new_ones(len(idx)))  # one-step transitions

    def state_dict(self) -> dict:
        return {
            "data": {k: v[: self.size].cpu() for k, v in self.data.items()},
            "size": self.size,
            "cursor": self.cursor,
            "pending": -1 if self._pending is None else self._pending,
        }

    def load_state_dict(self, state: dict) -> None:
        self.size, self.cursor = int(state["size"]), int(state["cursor"])
        self._pending = None if int(state["pending"]) < 0 else int(state["pending"])
        for k, v in state["data"].items():
            self.data[k][: self.size] = v.to(self.data[k].device)
