"""An offline dataset in memory, on the training device, sampled as the paper's code does:
`batch_sequences` windows of `sequence_length` consecutive transitions.

Steps are stored once (episodes concatenated along T); the next observation of step t is row
`next_index[t]`, so next_* fields cost no memory. A step ending its episode by termination points
at itself (its bootstrap is masked by done); a step ending it by truncation has no stored next
observation and is never sampled.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import os
import threading
import warnings
from collections import OrderedDict
from collections.abc import Callable, Hashable
from dataclasses import dataclass, field

import numpy as np
import torch

from recipe.batch import Batch

STEP_FIELDS = ("obs", "state", "actions", "legal", "rewards", "terminated", "truncated")


def _feed(digests, key: str, array: np.ndarray) -> None:
    array = np.ascontiguousarray(array)
    header = f"{key}{array.shape}{array.dtype.str}".encode()
    data = array.reshape(-1).view(np.uint8)  # the array's bytes, not copied (tobytes would copy a memory-mapped file whole)
    for digest in digests:
        digest.update(header)
        digest.update(data)


def steps_checksum(steps: dict[str, np.ndarray]) -> str:
    """sha256 over every step field's name, shape, dtype and bytes."""
    digest = hashlib.sha256()
    for key in STEP_FIELDS:
        _feed((digest,), key, steps[key])
    return digest.hexdigest()


def field_checksum(key: str, array: np.ndarray) -> str:
    """sha256 of one step field, as steps_checksum sees it: a corrupt file can then be named."""
    digest = hashlib.sha256()
    _feed((digest,), key, array)
    return digest.hexdigest()


def steps_checksums(steps: dict[str, np.ndarray]) -> tuple[str, dict[str, str]]:
    """steps_checksum and every field's field_checksum, reading each array once."""
    whole, fields = hashlib.sha256(), {}
    for key in STEP_FIELDS:
        digest = hashlib.sha256()
        _feed((whole, digest), key, steps[key])
        fields[key] = digest.hexdigest()
    return whole.hexdigest(), fields


ACTION_BOUND = 1.0 + 1e-3  # continuous actions live in [-1, 1] (float noise allowed); one-hot ones in {0, 1}


def check_steps(steps: dict[str, np.ndarray]) -> None:
    """obs [T, N, O], state [T, S], actions and legal [T, N, A], rewards [T, N], flags [T]."""
    missing = [k for k in STEP_FIELDS if k not in steps]
    if missing:
        raise ValueError(f"dataset is missing fields: {', '.join(missing)}")
    shapes = {k: np.shape(steps[k]) for k in STEP_FIELDS}
    ranks = {"obs": 3, "state": 2, "actions": 3, "legal": 3, "rewards": 2, "terminated": 1, "truncated": 1}
    for key, rank in ranks.items():
        if len(shapes[key]) != rank:
            raise ValueError(f"dataset field '{key}' has shape {shapes[key]}, expected rank {rank} (see recipe/batch.py)")
    t, n = shapes["obs"][:2]
    expected = {"state": (t,), "actions": (t, n), "legal": shapes["actions"], "rewards": (t, n), "terminated": (t,), "truncated": (t,)}
    for key, prefix in expected.items():
        if shapes[key][: len(prefix)] != prefix:
            raise ValueError(
                f"dataset field '{key}' has shape {shapes[key]}, expected it to start with {prefix} (T={t} steps, N={n} agents)"
            )
    illegal = ~np.asarray(steps["legal"], bool) & (np.asarray(steps["actions"]) != 0)  # one-hot on an illegal action
    if illegal.any():
        raise ValueError(f"dataset has {int(illegal.any(-1).sum())} agent-steps whose action is not legal")
    for key in ("obs", "state", "actions", "rewards"):  # a NaN trains to a 'diverged' result that is the data's fault
        bad = int(np.size(steps[key]) - np.count_nonzero(np.isfinite(steps[key])))
        if bad:
            raise ValueError(f"dataset field '{key}' has {bad} non-finite values (NaN or inf)")
    largest = float(np.abs(steps["actions"]).max()) if np.size(steps["actions"]) else 0.0
    if largest > ACTION_BOUND:
        raise ValueError(
            f"dataset field 'actions' reaches |a| = {largest:.4g}, outside [-1, 1]: the actors act through tanh (continuous) or "
            "one-hot (discrete); rescale the actions to the environment's action box"
        )


def episode_stats(rewards: np.ndarray, terminated: np.ndarray, truncated: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per episode of a step dict: team return (mean over agents of summed rewards), length, and
    whether the episode ended in the data (False for the last one when no flag closes it)."""
    rewards = np.asarray(rewards, np.float64).reshape(len(terminated), -1)
    ends = np.asarray(terminated, bool) | np.asarray(truncated, bool)
    closed = ends[-1]
    ends = ends.copy()
    ends[-1] = True
    end_index = np.flatnonzero(ends)
    starts = np.concatenate([[0], end_index[:-1] + 1])
    returns = np.add.reduceat(rewards.mean(-1), starts)
    lengths = end_index - starts + 1
    ended = np.ones(len(end_index), bool)
    ended[-1] = closed
    return returns, lengths, ended


def episode_summary(
    rewards: np.ndarray, terminated: np.ndarray, truncated: np.ndarray, unfinished: np.ndarray | None = None
) -> dict[str, float]:
    """Statistics of a step dict's episodes: counts (terminated, truncated, unfinished: the last one
    when no flag closes it, and the ends `unfinished` marks, such as a vault's row cuts), and the
    team return and length over the finished ones (over all of them if none finished)."""
    terminated, truncated = np.asarray(terminated, bool), np.asarray(truncated, bool)
    returns, lengths, ended = episode_stats(rewards, terminated, truncated)
    ends = np.flatnonzero(terminated | truncated)
    if unfinished is not None:
        ended[: len(ends)] &= ~np.asarray(unfinished, bool)[ends]
    chosen = ended if ended.any() else np.ones_like(ended)
    closed_by_truncation = truncated & ~(np.zeros_like(truncated) if unfinished is None else np.asarray(unfinished, bool))
    return {
        "transitions": int(len(terminated)),
        "episodes": int(len(returns)),
        "unfinished_episodes": int((~ended).sum()),
        "terminated_episodes": int(terminated.sum()),
        "truncated_episodes": int(closed_by_truncation.sum()),
        "episode_return_mean": float(returns[chosen].mean()),
        "episode_return_std": float(returns[chosen].std()),
        "episode_return_min": float(returns[chosen].min()),
        "episode_return_max": float(returns[chosen].max()),
        "episode_length_mean": float(lengths[chosen].mean()),
    }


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


CACHE_ENV = "RECIPE_DATA_CACHE"  # how many datasets a process keeps (default 2; 0: none)
_cache: OrderedDict[Hashable, tuple[Hashable, OfflineData]] = OrderedDict()
_cache_lock = threading.Lock()


def cache_size() -> int:
    return max(0, int(os.environ.get(CACHE_ENV, "2")))


def cached(key: Hashable, version: Hashable, load: Callable[[], OfflineData]) -> OfflineData:
    """The dataset `load()` reads, kept in this process for its next runs (a serial sweep, a Ray
    worker's next task): a later call with the same `key` (what names it: its folder and the
    rules it is read under) and `version` (of its files: recipe.data.store.files_version, taken
    before reading them) shares its tensors and gets its own copy of the metadata; another version
    reads it again. Only the last `cache_size()` datasets are kept (memory-mapped files are shared
    with other processes through the OS page cache; a vault's converted arrays are this process's)."""
    size = cache_size()
    with _cache_lock:
        hit = _cache.get(key)
        if hit is not None and hit[0] == version:
            _cache.move_to_end(key)
            return _shared(hit[1])
        _cache.pop(key, None)  # a stale version is dropped before the new one is read
    data = load()
    if size:
        with _cache_lock:
            _cache[key] = (version, data)
            _cache.move_to_end(key)
            while len(_cache) > size:
                _cache.popitem(last=False)
    return _shared(data)


def clear_cache() -> None:
    with _cache_lock:
        _cache.clear()


def _shared(data: OfflineData) -> OfflineData:
    return dataclasses.replace(data, metadata=copy.deepcopy(data.metadata))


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
