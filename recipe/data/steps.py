"""A dataset's steps as numpy arrays (a dict of STEP_FIELDS), their checks, checksums and episode
statistics, and the process's cache of datasets read. Torch-free: sweep plans, data tools and
the task table read datasets' metadata without importing torch (recipe.data.offline holds the
tensors a run trains on)."""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import os
import threading
from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import TypeVar

import numpy as np

Data = TypeVar("Data")  # recipe.data.offline.OfflineData: any dataclass with `metadata`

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


CACHE_ENV = "RECIPE_DATA_CACHE"  # how many datasets a process keeps (default 2; 0: none)
_cache: OrderedDict[Hashable, tuple[Hashable, object]] = OrderedDict()
_cache_lock = threading.Lock()


def cache_size() -> int:
    return max(0, int(os.environ.get(CACHE_ENV, "2")))


def cached(key: Hashable, version: Hashable, load: Callable[[], Data]) -> Data:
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


def _shared(data: Data) -> Data:
    return dataclasses.replace(data, metadata=copy.deepcopy(data.metadata))
