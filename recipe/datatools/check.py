"""`recipe data check DATASET --task TASK`: does a dataset agree with the environment a run would
train and evaluate it in? One row per check (passed, failed or skipped, and what was measured),
so a user knows before launching 16,384 runs.

- sizes: agents, observation, state and action sizes, discrete or not, against the layout's spec;
- actions: continuous actions inside [-1, 1] (a few outside are noted, not failed: evaluation clips);
- episodes: none longer than the episode limit, and how their ends were read (terminated,
  truncated, the time-limit rule of recipe/data/vault.py);
- the layout's own signature (`env.signature`, where the layout's class defines one, not inherited: the one-hot slots,
  standardised rows, Ant's zero contact dims, one world seen by every agent, ...);
- first observations: each episode's first observations inside the envelope of the
  environment's own resets (widened by half its range per dimension);
- rewards: recomputed by the environment from each sampled step's own state and action
  (`env.replay_rewards`, where a layout can rebuild its state from observations).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from recipe.data.offline import OfflineData
from recipe.tasks import Task

RESETS = 64  # environment resets the first observations are compared with
REWARD_SAMPLE = 2000  # steps whose rewards are replayed
INSIDE_FRACTION = 0.95  # of first observations that must lie in the reset envelope
REWARD_FRACTION = 0.9  # of replayed steps whose reward must agree


def _row(check: str, passed: bool | None, detail: str) -> dict[str, Any]:
    return {"check": check, "status": {True: "pass", False: "FAIL", None: "skip"}[passed], "detail": detail}


def _sizes(task: Task, data: OfflineData) -> dict[str, Any]:
    spec = task.spec
    wanted = {
        "agents": spec.n_agents,
        "obs_dim": spec.obs_dim,
        "state_dim": spec.state_dim,
        "action_dim": spec.action_dim,
        "discrete": spec.discrete,
    }
    have = {
        "agents": data.obs.shape[1],
        "obs_dim": data.obs.shape[2],
        "state_dim": data.state.shape[1],
        "action_dim": data.actions.shape[2],
        "discrete": data.metadata.get("discrete", spec.discrete),
    }
    wrong = [f"{k} {have[k]} (dataset) vs {v} (environment)" for k, v in wanted.items() if have[k] != v]
    return _row("sizes", not wrong, "; ".join(wrong) or ", ".join(f"{k} {v}" for k, v in wanted.items()))


def _actions(task: Task, actions: np.ndarray) -> dict[str, Any]:
    if task.spec.discrete:
        return _row("actions in [-1, 1]", None, "discrete actions")
    outside = float((np.abs(actions) > 1 + 1e-6).mean())
    return _row("actions in [-1, 1]", outside <= 0.1, f"{outside:.2%} of action entries outside (max |a| {np.abs(actions).max():.3g})")


def _episodes(task: Task, data: OfflineData, ends: np.ndarray, firsts: np.ndarray) -> dict[str, Any]:
    meta, limit = data.metadata, task.spec.episode_limit
    longest = int((ends - firsts + 1).max())
    counts = ", ".join(f"{k} {meta[k]}" for k in ("episodes", "terminated_episodes", "truncated_episodes") if k in meta)
    rule = meta.get("time_limit_rule")
    how = f"; time-limit rule: {rule}" if rule else ""
    return _row("episodes within the limit", longest <= limit, f"longest {longest} steps, limit {limit}; {counts}{how}")


def _first_observations(env, obs: np.ndarray, firsts: np.ndarray) -> dict[str, Any]:
    resets = np.stack([env.reset(seed=seed).obs for seed in range(RESETS)])  # [R, N, O]
    low, high = resets.min(0), resets.max(0)
    margin = 0.5 * (high - low) + 1e-6
    first = obs[firsts]  # [E, N, O]
    inside = ((first >= low - margin) & (first <= high + margin)).all(-1)  # [E, N]
    fraction = float(inside.mean())
    worst = np.unravel_index(np.argmax(np.maximum(low - margin - first, first - high - margin).max(0)), low.shape)
    detail = f"{fraction:.1%} of {inside.size} first agent-observations inside the envelope of {RESETS} resets"
    if fraction < 1:
        detail += f" (furthest out: agent {worst[0]}, dim {worst[1]})"
    return _row("first observations vs resets", fraction >= INSIDE_FRACTION, detail)


def _rewards(task: Task, env, obs: np.ndarray, actions: np.ndarray, rewards: np.ndarray, positions: np.ndarray) -> dict[str, Any]:
    if not hasattr(env, "replay_rewards"):
        return _row("rewards recomputed", None, f"layout '{task.current.name}' cannot rebuild a state from observations")
    rng = np.random.default_rng(0)
    sample = np.sort(rng.choice(positions, size=min(REWARD_SAMPLE, len(positions)), replace=False))
    replayed = env.replay_rewards(obs[sample], actions[sample])
    recorded = rewards[sample].mean(-1)
    error = np.abs(replayed - recorded)
    agree = float((error <= 0.05 + 0.02 * np.abs(recorded)).mean())
    detail = (
        f"{agree:.1%} of {len(sample)} replayed steps agree (|diff| <= 0.05 + 2%); |diff| median {np.median(error):.3g}, "
        f"p99 {np.quantile(error, 0.99):.3g}; mean reward recorded {recorded.mean():.4g}, replayed {replayed.mean():.4g}"
    )
    return _row("rewards recomputed", agree >= REWARD_FRACTION, detail)


def check_dataset(task: Task, data: OfflineData) -> list[dict[str, Any]]:
    """The table: one dict per check (check, status pass | FAIL | skip, detail)."""
    rows = [_sizes(task, data)]
    if rows[0]["status"] != "pass":
        return rows + [_row(name, None, "sizes differ") for name in ("actions in [-1, 1]", "signature", "first observations", "rewards")]
    obs, state = data.obs.numpy(), data.state.numpy()
    actions, rewards = data.actions.numpy(), data.rewards.numpy()
    ends = np.flatnonzero(np.asarray(data.next_index) == np.arange(len(obs)))  # an episode's last step points at itself
    firsts = np.concatenate([[0], ends[:-1] + 1])
    rows += [_actions(task, actions), _episodes(task, data, ends, firsts)]
    env = task.make_env()
    try:
        # A layout's own: a subclass that changes the observations must not pass its parent's checks
        # (an environment keeps its parent's by naming it: `signature = Parent.signature`).
        signature = vars(type(env))["signature"](env, obs, state) if "signature" in vars(type(env)) else None
        if signature is None:
            rows.append(_row("signature", None, f"layout '{task.current.name}' has none of its own"))
        rows += [_row(f"signature: {name}", passed, detail) for name, passed, detail in signature or []]
        rows += [_first_observations(env, obs, firsts), _rewards(task, env, obs, actions, rewards, np.asarray(data.sample_positions))]
    finally:
        env.close()
    return rows
