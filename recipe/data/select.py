"""Picking a task's tiers from one online training run's behaviour-policy snapshots (`recipe data
policies`): each snapshot's return, then expert, medium and the replay schedule into a new
tiers.json version (recipe/data/build.py builds them)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from recipe.data.build import _LOGGED, rollout, tier_files, tiers_of
from recipe.data.meta import policy_folder
from recipe.data.steps import episode_stats
from recipe.envs.base import MultiAgentEnv
from recipe.policy import load_policy


def snapshot_returns(env: MultiAgentEnv, snapshots: Path, episodes: int, noise: float, seed: int = 777) -> dict[int, float]:
    """Mean team return of every snapshot actor_<update>.pt over `episodes` episodes at `noise`."""
    out = {}
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        for file in tqdm(sorted(snapshots.glob("actor_*.pt")), desc="evaluate snapshots", leave=False, **_LOGGED):
            steps = rollout(env, [([load_policy(file)[0]], [noise], episodes, None)], seed=seed)
            returns, _, _ = episode_stats(steps["rewards"], steps["terminated"], steps["truncated"])
            out[int(file.stem.split("_")[1])] = float(np.mean(returns))
    finally:
        torch.set_num_threads(threads)
    return out


def select_tiers(
    task_name: str,
    snapshots: Path,
    eval_returns: dict[int, float],
    random_return: float,
    smac_style: bool,
    size: int,
    training: dict | None = None,
) -> dict:
    """Pick tiers from the snapshots of one online training run (update -> its evaluation return)
    and write tiers.json (a new dataset version) with the chosen snapshots beside it.

    MA-MuJoCo / MPE names: expert = the best snapshot; medium = the snapshot before it whose return
    is nearest the midpoint of the random policy's and the expert's (half the expert's normalized
    score, for returns of any sign), refused if it is not above random; medium_replay = the run's replay
    buffer up to medium: `learning_starts` random steps, then each snapshot for the
    `policy_every` environment steps it collected (one environment step per update);
    medium_expert = both. `size`: transitions per expert / medium tier. SMAC-style maps get
    OG-MARL's SMAC names (good, medium, poor, replay), `size` episodes each. `training`: the run's
    config (learning_starts, policy_every, exploration_noise), recorded in tiers.json."""
    import shutil

    training = training or {}
    steps = sorted(eval_returns)
    best = max(steps, key=lambda s: eval_returns[s])
    before = [s for s in steps if s < best] or [best]
    name = lambda s: f"actor_{s:08d}.pt"  # noqa: E731
    previous = tiers_of(task_name)
    # Medium: halfway between the random policy and the expert, which holds for returns of any sign
    # (half the expert's return would be below random for an MPE expert of -24 against random -25.8).
    target = random_return + 0.5 * (eval_returns[best] - random_return)
    medium = min(before, key=lambda s: abs(eval_returns[s] - target))
    if not eval_returns[medium] > random_return:
        raise ValueError(
            f"select_tiers {task_name}: the snapshot nearest the midpoint {target:.4g} (update {medium}, return "
            f"{eval_returns[medium]:.4g}) is not above the random policy's return {random_return:.4g}; no medium tier "
            "(train the behaviour run longer, or evaluate more snapshots)"
        )
    if smac_style:
        tiers = {
            "good": {"policies": [name(best)], "episodes": size, "noise": 0.05},
            "medium": {"policies": [name(medium)], "episodes": size, "noise": 0.05},
            "poor": {"policies": [name(steps[0])], "episodes": size, "noise": 0.3},
            "replay": {"policies": [name(s) for s in steps], "episodes": size, "noise": 0.2},
        }
        combined = {}
    else:
        every = int(training.get("policy_every") or (steps[1] - steps[0] if len(steps) > 1 else steps[0]))
        warmup = int(training.get("learning_starts", 0))
        noise = float(training.get("exploration_noise", 0.1))
        saved = sorted({int(f.stem.split("_")[1]) for f in snapshots.glob("actor_*.pt")} | set(steps))  # evaluated or not
        schedule = ([["random", warmup]] if warmup else []) + [[name(s), every] for s in saved if s <= medium]
        tiers = {
            "expert": {"policies": [name(best)], "transitions": size, "noise": 0.1},
            "medium": {"policies": [name(medium)], "transitions": size, "noise": 0.1},
            "medium_replay": {"schedule": schedule, "noise": noise},
        }
        combined = {"medium_expert": ["expert", "medium"]}
    out = policy_folder(task_name)
    out.mkdir(parents=True, exist_ok=True)
    keep = {f for t in tiers.values() for f in tier_files(t)} - {"random", "scripted"}
    for file in keep:
        shutil.copy(snapshots / file, out / file)
    for stale in set(p.name for p in out.glob("*.pt")) - keep:  # the previous version's: in git history
        (out / stale).unlink()
    earlier = {str(previous.get("version", 1)): previous.get("checksums", {})} if previous["tiers"] else {}  # the report's lookup
    spec = {
        "version": int(previous.get("version", 1)) + 1 if previous["tiers"] else 1,
        "tiers": tiers,
        "combined": combined,
        "selection": {"eval_returns": {str(s): eval_returns[s] for s in steps}, "random_return": random_return},
        "training": training,
        "previous": previous.get("previous", {}) | earlier,
    }
    (out / "tiers.json").write_text(json.dumps(spec, indent=1))
    return spec
