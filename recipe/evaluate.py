"""Decentralized evaluation: each agent acts from its own observation with the actor's mode
(argmax over its legal actions when discrete); N seeded episodes."""

from __future__ import annotations

import numpy as np
import torch

from recipe.envs.base import MultiAgentEnv
from recipe.nets import Actor


@torch.no_grad()
def evaluate(env: MultiAgentEnv, actor: Actor, episodes: int, seed: int, device: torch.device) -> dict[str, float]:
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
    return {"eval_return_mean": float(r.mean()), "eval_return_std": float(r.std()), "eval_return_min": float(r.min()), "eval_return_max": float(r.max())}
