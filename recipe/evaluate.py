"""Decentralized evaluation: each agent acts from its own observation with the actor's mode
(argmax over its legal actions when discrete); N seeded episodes; return statistics and the
normalized score where the task has a reference."""

from __future__ import annotations

import numpy as np
import torch

from recipe.envs.base import MultiAgentEnv
from recipe.nets import Actor
from recipe.scores import normalized_score


@torch.no_grad()
def evaluate(env: MultiAgentEnv, actor: Actor, episodes: int, seed: int, device: torch.device, task: str | None = None) -> dict[str, float]:
    returns = []
    for episode in range(episodes):
        ts = env.reset(seed=seed + episode)
        total = 0.0
        for _ in range(env.spec.episode_limit):
            obs = torch.as_tensor(ts.obs, device=device).unsqueeze(0)
            legal = torch.as_tensor(ts.legal, device=device).unsqueeze(0)
            action = actor.mode(obs, legal)[0].cpu().numpy()  # [N, A]
            ts = env.step(action.argmax(-1) if env.spec.discrete else action)
            total += float(np.mean(ts.rewards))  # team reward
            if ts.last:
                break
        returns.append(total)
    r = np.asarray(returns)
    out = {
        "eval_return_mean": float(r.mean()),
        "eval_return_std": float(r.std()),
        "eval_return_min": float(r.min()),
        "eval_return_max": float(r.max()),
    }
    score = normalized_score(task, out["eval_return_mean"]) if task else None
    if score is not None:
        out["eval_normalized_mean"] = score
    return out


def random_legal_actions(legal: np.ndarray, discrete: bool, rng: np.random.Generator) -> np.ndarray:
    """A uniformly random legal action per agent: [N] int, or [N, A] in [-1, 1]."""
    if discrete:
        return np.array([rng.choice(np.flatnonzero(row)) for row in legal])
    return rng.uniform(-1.0, 1.0, legal.shape).astype(np.float32)


def random_episode_return(env: MultiAgentEnv, seed: int) -> float:
    rng = np.random.default_rng(seed)
    ts, total = env.reset(seed=seed), 0.0
    for _ in range(env.spec.episode_limit):
        ts = env.step(random_legal_actions(ts.legal, env.spec.discrete, rng))
        total += float(np.mean(ts.rewards))
        if ts.last:
            break
    return total
