"""Datasets the project builds itself: roll out committed behaviour policies in the task's real
environment, deterministically (seeded resets and noise, one CPU thread), into the cache.

Each task with behaviour policies has `recipe/data/policies/<task>/tiers.json`:
    {"tiers": {"<quality>": {"policies": ["actor_....pt", ...], "episodes": N, "noise": sigma}, ...},
     "combined": {"medium_expert": ["expert", "medium"]}}
Episodes of a tier cycle over its policies (a replay-like tier lists many training snapshots) and,
if `noise` is a list, over its noise levels. The policy "scripted" is the environment's own
controller (SMAX's heuristic).
Continuous actions get Gaussian noise of std `noise` (clipped to [-1, 1]); discrete ones a random
legal action with probability `noise`. The same command gives the same checksum.
"""

from __future__ import annotations

import json
import os
import platform
import warnings
from importlib import metadata as importlib_metadata
from pathlib import Path

import numpy as np
import torch

from recipe.data.store import CorruptDataset, is_dataset, load_dataset, save_dataset
from recipe.envs.base import MultiAgentEnv
from recipe.evaluate import random_legal_actions
from recipe.policy import load_policy

POLICY_ROOT = Path(__file__).parent / "policies"


def cache_dir() -> Path:
    return Path(os.environ.get("RECIPE_DATA_DIR", Path.home() / ".cache" / "marl-recipe" / "datasets"))


def tiers_of(task: str) -> dict:
    file = POLICY_ROOT / task / "tiers.json"
    return json.loads(file.read_text()) if file.is_file() else {"tiers": {}, "combined": {}}


def qualities(task: str) -> tuple[str, ...]:
    spec = tiers_of(task)
    return tuple(spec["tiers"]) + tuple(spec.get("combined", {}))


def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for lib in ("mujoco", "gymnasium", "gymnasium-robotics", "mpe2", "pettingzoo", "jaxmarl", "torch"):
        try:
            out[lib] = importlib_metadata.version(lib)
        except importlib_metadata.PackageNotFoundError:
            pass
    return out


@torch.no_grad()
def rollout(env: MultiAgentEnv, actors: list, episodes: int, noise: float | list[float], seed: int) -> dict[str, np.ndarray]:
    """`episodes` episodes cycling over `actors` (and noise levels); steps in the layout of
    recipe.data.offline. An actor "scripted" is the environment's own controller."""
    spec, rng = env.spec, np.random.default_rng(seed)
    noises = noise if isinstance(noise, list) else [noise]
    out: dict[str, list] = {k: [] for k in ("obs", "state", "actions", "legal", "rewards", "terminated", "truncated")}
    for episode in range(episodes):
        actor, eps = actors[episode % len(actors)], noises[episode % len(noises)]
        ts = env.reset(seed=seed + episode)
        for t in range(spec.episode_limit):
            if actor == "scripted":
                greedy = np.eye(spec.action_dim, dtype=np.float32)[env.scripted_actions()]
            else:
                obs, legal = torch.as_tensor(ts.obs).unsqueeze(0), torch.as_tensor(ts.legal).unsqueeze(0)
                greedy = actor.mode(obs, legal)[0].numpy()
            if spec.discrete:
                action = greedy.argmax(-1)
                explore = rng.random(spec.n_agents) < eps
                action = np.where(explore, random_legal_actions(ts.legal, True, rng), action)
                stored = np.eye(spec.action_dim, dtype=np.float32)[action]
            else:
                action = stored = np.clip(greedy + rng.normal(0.0, eps, greedy.shape), -1.0, 1.0).astype(np.float32)
            nxt = env.step(action)
            truncated = nxt.truncated or (t == spec.episode_limit - 1 and not nxt.terminated)
            for key, value in (
                ("obs", ts.obs),
                ("state", ts.state),
                ("actions", stored),
                ("legal", ts.legal),
                ("rewards", nxt.rewards),
                ("terminated", nxt.terminated),
                ("truncated", truncated),
            ):
                out[key].append(value)
            if nxt.terminated or truncated:
                break
            ts = nxt
    return {k: np.asarray(v) for k, v in out.items()}


def dataset_path(task: str, quality: str) -> Path:
    return cache_dir() / task.replace(":", "_") / quality


def build(task_name: str, quality: str, make_env, force: bool = False) -> Path:
    """Build (or find in the cache) TASK/QUALITY; returns its folder."""
    spec = tiers_of(task_name)
    path = dataset_path(task_name, quality)
    if is_dataset(path) and not force:
        try:
            load_dataset(path)  # verified once per version of its files
            return path
        except CorruptDataset as exc:
            warnings.warn(f"{exc}: rebuilding {task_name}/{quality}", stacklevel=2)
    if quality in spec.get("combined", {}):
        parts = [load_dataset(build(task_name, q, make_env))[0] for q in spec["combined"][quality]]
        steps = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
        source = {"combined": spec["combined"][quality]}
    elif quality in spec["tiers"]:
        tier = spec["tiers"][quality]
        loaded = [
            ("scripted", {"sha256": "", "step": 0}) if f == "scripted" else load_policy(POLICY_ROOT / task_name / f)
            for f in tier["policies"]
        ]
        env = make_env()
        threads = torch.get_num_threads()
        torch.set_num_threads(1)  # bitwise the same actions, so the same checksum, on any machine's thread count
        try:
            steps = rollout(env, [a for a, _ in loaded], tier["episodes"], tier["noise"], seed=tier.get("seed", 12345))
        finally:
            torch.set_num_threads(threads)
            env.close()
        source = {
            "policies": [
                {"file": f, "sha256": m["sha256"], "trained_updates": m["step"]} for f, (_, m) in zip(tier["policies"], loaded, strict=True)
            ],
            "episodes": tier["episodes"],
            "noise": tier["noise"],
        }
    else:
        raise ValueError(
            f"dataset: task '{task_name}' has no built quality '{quality}'; allowed: {', '.join(qualities(task_name)) or 'none'}"
        )
    env = make_env()
    env_meta = {
        "family": type(env).__name__,
        "repr": repr(env),
        "obs_dims": list(env.spec.obs_dims),
        "state_dim": env.spec.state_dim,
        "action_dim": env.spec.action_dim,
        "discrete": env.spec.discrete,
        "episode_limit": env.spec.episode_limit,
    }
    env.close()
    save_dataset(
        path,
        steps,
        {
            "source": "marl-recipe build",
            "task": task_name,
            "quality": quality,
            "behaviour": source,
            "environment": env_meta,
            "versions": _versions(),
        },
    )
    return path


def reference(task_name: str, make_env) -> tuple[float, float] | None:
    """The paper's rule over our tiers: min = lowest medium_replay (or replay / poor) episode
    return, max = highest expert (or good) episode return."""
    from recipe.data.store import load_meta

    names = qualities(task_name)
    low = next((q for q in ("medium_replay", "replay", "poor") if q in names), None)
    high = next((q for q in ("expert", "good") if q in names), None)
    if low is None or high is None:
        return None
    return load_meta(build(task_name, low, make_env))["episode_return_min"], load_meta(build(task_name, high, make_env))[
        "episode_return_max"
    ]


def select_tiers(
    task_name: str, snapshots: Path, eval_returns: dict[int, float], random_return: float, smac_style: bool, episodes: int
) -> dict:
    """Pick tiers from the snapshots of one online training run (step -> its evaluation return):
    expert/good = the best snapshot; medium = the one closest to halfway between the random
    policy and the best, before it; medium_replay/replay = every snapshot up to medium (the
    training's own replay); poor = the first snapshot. SMAC-style maps get OG-MARL's SMAC names
    (good, medium, poor, replay), the others the MA-MuJoCo ones. Copies them into the policy folder."""
    import shutil

    steps = sorted(eval_returns)
    best = max(steps, key=lambda s: eval_returns[s])
    target = random_return + 0.5 * (eval_returns[best] - random_return)
    before = [s for s in steps if s < best] or [best]
    medium = min(before, key=lambda s: abs(eval_returns[s] - target))
    name = lambda s: f"actor_{s:08d}.pt"  # noqa: E731
    replay = [name(s) for s in steps if s <= medium]
    if smac_style:
        tiers = {
            "good": {"policies": [name(best)], "episodes": episodes, "noise": 0.05},
            "medium": {"policies": [name(medium)], "episodes": episodes, "noise": 0.05},
            "poor": {"policies": [name(steps[0])], "episodes": episodes, "noise": 0.3},
            "replay": {"policies": [name(s) for s in steps], "episodes": episodes, "noise": 0.2},
        }
        combined = {}
    else:
        tiers = {
            "expert": {"policies": [name(best)], "episodes": episodes, "noise": 0.1},
            "medium": {"policies": [name(medium)], "episodes": episodes, "noise": 0.1},
            "medium_replay": {"policies": replay, "episodes": episodes, "noise": 0.3},
        }
        combined = {"medium_expert": ["expert", "medium"]}
    out = POLICY_ROOT / task_name
    out.mkdir(parents=True, exist_ok=True)
    for file in {f for t in tiers.values() for f in t["policies"]}:
        shutil.copy(snapshots / file, out / file)
    spec = {
        "tiers": tiers,
        "combined": combined,
        "selection": {"eval_returns": {str(s): eval_returns[s] for s in steps}, "random_return": random_return},
    }
    (out / "tiers.json").write_text(json.dumps(spec, indent=1))
    return spec
