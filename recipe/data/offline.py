"""An offline dataset in memory, on the training device, sampled as the paper's code does:
`batch_sequences` windows of `sequence_length` consecutive transitions.

Steps are stored once (episodes concatenated along T); the next observation of step t is row
`next_index[t]`, so next_* fields cost no memory. A step ending its episode by termination points
at itself (its bootstrap is masked by done); a step ending it by truncation has no stored next
observation and is never sampled.
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass, field

import numpy as np
import torch

from recipe.batch import Batch
from recipe.data.steps import check_steps, steps_checksum


@dataclass
class OfflineData:
    obs: torch.Tensor  # [T, N, O]
    state: torch.Tensor  # [T, S]
    actions: torch.Tensor  # [T, N, A]
    legal: torch.Tensor  # [T, N, A] bool
    rewards: torch.Tensor  # [T, N]
    terminated: torch.Tensor  # [T] float
    next_index: torch.Tensor  # [T] long
    sample_positions: torch.Tensor  # [V] long: the steps that can be sampled
    checksum: str
    metadata: dict = field(default_factory=dict)
    horizon: torch.Tensor | None = None  # [T] float: steps each transition spans (over_steps); None: one

    @classmethod
    def from_steps(cls, steps: dict[str, np.ndarray], metadata: dict | None = None, checksum: str | None = None) -> OfflineData:
        """`checksum`: steps_checksum(steps) when the caller already knows it (a dataset folder's,
        verified by recipe.data.store.load_dataset); None hashes the arrays."""
        check_steps(steps)
        terminated = np.asarray(steps["terminated"], dtype=bool)
        truncated = np.asarray(steps["truncated"], dtype=bool)
        t = len(terminated)
        index = np.arange(t)
        ends = terminated | truncated
        ends[-1] = True  # an unfinished last episode cannot bootstrap past the end of the data
        next_index = np.where(ends, index, index + 1)
        can_sample = ~ends | terminated
        if not can_sample.any():
            raise ValueError("dataset has no transition with a next observation")
        with warnings.catch_warnings():  # memory-mapped arrays are read-only; the trainer never writes them
            warnings.filterwarnings("ignore", message="The given NumPy array is not writable")
            return cls._from_checked(steps, metadata, index, next_index, can_sample, terminated, checksum)

    @classmethod
    def _from_checked(cls, steps, metadata, index, next_index, can_sample, terminated, checksum=None) -> OfflineData:
        return cls(
            obs=torch.as_tensor(steps["obs"], dtype=torch.float32),
            state=torch.as_tensor(steps["state"], dtype=torch.float32),
            actions=torch.as_tensor(steps["actions"], dtype=torch.float32),
            legal=torch.as_tensor(steps["legal"], dtype=torch.bool),
            rewards=torch.as_tensor(steps["rewards"], dtype=torch.float32),
            terminated=torch.as_tensor(terminated, dtype=torch.float32),
            next_index=torch.as_tensor(next_index, dtype=torch.long),
            sample_positions=torch.as_tensor(index[can_sample], dtype=torch.long),
            checksum=checksum or steps_checksum(steps),
            metadata=dict(metadata or {}),
        )

    def __len__(self) -> int:
        return len(self.sample_positions)

    def to(self, device: torch.device) -> OfflineData:
        tensors = {
            k: getattr(self, k).to(device)
            for k in ("obs", "state", "actions", "legal", "rewards", "terminated", "next_index", "sample_positions")
        }
        horizon = self.horizon.to(device) if self.horizon is not None else None
        return OfflineData(**tensors, checksum=self.checksum, metadata=self.metadata, horizon=horizon)

    def over_steps(self, n: int, discount: float) -> OfflineData:
        """The same sampleable transitions as n-step ones, for an n-step target: from step t, up to n
        steps of its episode, k of them (fewer where it terminates, or where the next step has no
        stored next observation: a truncated end). rewards = sum_{j<k} discount^j r_{t+j};
        terminated: whether step t+k-1 terminated; next_index: the step after it; horizon: k."""
        t = torch.arange(len(self.terminated), device=self.terminated.device)
        sampleable = torch.zeros_like(t, dtype=torch.bool)
        sampleable[self.sample_positions] = True
        last, reward, done, steps = t, self.rewards.clone(), self.terminated.clone(), torch.ones_like(self.terminated)
        going = (done == 0) & (self.next_index != t)  # the episode goes on past this step
        for j in range(1, n):
            nxt = self.next_index[last]
            step = going & sampleable[nxt]
            reward = reward + step.unsqueeze(-1) * (discount**j) * self.rewards[nxt]
            last = torch.where(step, nxt, last)
            done = torch.where(step, self.terminated[nxt], done)
            steps = steps + step
            going = step & (self.terminated[nxt] == 0) & (self.next_index[nxt] != nxt)
        return dataclasses.replace(self, rewards=reward, terminated=done, next_index=self.next_index[last], horizon=steps)

    def sample(self, sequences: int, length: int, generator: torch.Generator) -> Batch:
        """`sequences` windows of `length` consecutive sampleable steps (wrapping at the end): a
        run alone's batch, the one member of `sample_members` (the same draws and the same rows)."""
        return Batch(*(field[0] for field in self.sample_members([generator], sequences, length)))

    def sample_members(self, generators: list[torch.Generator], sequences: int, length: int) -> Batch:
        """Each member's batch from its own generator, stacked [K, B, ...]: the windows each member
        alone draws, gathered in one indexing per field (a pack's, recipe.packed)."""
        n = len(self.sample_positions)
        device = self.sample_positions.device
        starts = torch.stack([torch.randint(n, (sequences, 1), generator=g, device=device) for g in generators])  # [K, S, 1]
        idx = self.sample_positions[((starts + torch.arange(length, device=device)) % n).reshape(-1)]  # [K * B]
        nxt = self.next_index[idx]
        k = len(generators)

        def take(field: torch.Tensor, rows: torch.Tensor) -> torch.Tensor:
            return field[rows].view(k, -1, *field.shape[1:])

        return Batch(
            obs=take(self.obs, idx),
            state=take(self.state, idx),
            actions=take(self.actions, idx),
            legal=take(self.legal, idx),
            rewards=take(self.rewards, idx),
            done=take(self.terminated, idx),
            next_obs=take(self.obs, nxt),
            next_state=take(self.state, nxt),
            next_actions=take(self.actions, nxt),
            next_legal=take(self.legal, nxt),
            steps=take(self.horizon, idx) if self.horizon is not None else self.terminated.new_ones(k, len(idx) // k),
        )


def random_data(spec, steps: int, seed: int = 0) -> OfflineData:
    """Random transitions of an EnvSpec's shapes in 1000-step episodes (benchmarks, pack timing)."""
    rng = np.random.default_rng(seed)
    n, o, a = spec.n_agents, spec.obs_dim, spec.action_dim
    terminated = np.zeros(steps, bool)
    terminated[999::1000] = True
    return OfflineData.from_steps(
        {
            "obs": rng.standard_normal((steps, n, o), dtype=np.float32),
            "state": rng.standard_normal((steps, spec.state_dim), dtype=np.float32),
            "actions": rng.uniform(-1, 1, (steps, n, a)).astype(np.float32),
            "legal": np.ones((steps, n, a), bool),
            "rewards": rng.standard_normal((steps, n), dtype=np.float32),
            "terminated": terminated,
            "truncated": np.zeros(steps, bool),
        }
    )
