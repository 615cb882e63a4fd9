"""Decentralized evaluation: each agent acts from its own observation with the actor's mode
(argmax over its legal actions when discrete); N seeded episodes; return statistics and the
normalized score where the task has a reference.

`evaluate_many` runs the episodes of K actors (a pack's members) together, one environment copy
per episode from an `EvalEnvs` pool that a run keeps between its evaluations, with one forward per
actor per step over its running episodes; `evaluate` runs one actor's episodes one after another
in the env it is given. Both compute actions with `greedy_actions`, which multiplies each row by
the weights on its own (a matmul's blocking, and so its last bits, depend on the number of rows,
and a 1000-step MuJoCo episode grows those into another return): on the CPU an episode's return
is the same bit for bit however many others step beside it (tests/test_evaluate_vectorized.py)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from recipe.envs.base import MultiAgentEnv, TimeStep
from recipe.nets import ILLEGAL_LOGIT, Actor, with_agent_ids
from recipe.references import normalized_score

# Envs whose every copy jit-compiles its own reset and step (recipe/envs/smax.py): one copy, whose
# episodes then run one after another.
ONE_COPY = ("SMAX",)


class EvalEnvs:
    """Copies of one environment for `evaluate_many`, made when first needed and kept for the next
    evaluation (one only of an env in ONE_COPY); copies that can step faster with identical results
    do (`enable_fast_steps`)."""

    def __init__(self, make_env: Callable[[], MultiAgentEnv]):
        self.make_env, self.envs = make_env, []

    def take(self, n: int) -> list[MultiAgentEnv]:
        while len(self.envs) < n and not (self.envs and type(self.envs[0]).__name__ in ONE_COPY):
            env = self.make_env()
            if hasattr(env, "enable_fast_steps"):
                env.enable_fast_steps()
            self.envs.append(env)
        return self.envs[:n]

    def close(self) -> None:
        for env in self.envs:
            env.close()
        self.envs = []


def _linear(layer: nn.Linear, x: torch.Tensor) -> torch.Tensor:
    """layer(x) for rows x [M, 1, in] -> [M, 1, out], each row its own 1 x in x out product: one
    batched matmul, the same kernel for every row whatever their number (chunks of rows keep the
    batch's weights near 16 MiB)."""
    chunk = max(1, (1 << 22) // layer.weight.numel())
    if len(x) > chunk:
        return torch.cat([_linear(layer, part) for part in x.split(chunk)])
    # the weights copied into fresh (aligned) buffers: a pack member's are views at some offset into
    # its pack's flat buffer (recipe.flat), and MKL's kernels round by the alignment of their input
    weight, bias = layer.weight.t().contiguous(), layer.bias.clone()
    return torch.baddbmm(bias, x, weight.expand(len(x), -1, -1))


@torch.no_grad()
def greedy_actions(actor: Actor, obs: torch.Tensor, legal: torch.Tensor) -> np.ndarray:
    """actor.mode's action for obs [B, N, O] (up to float rounding, row by row): [B, N] ints
    (discrete) or [B, N, A] floats. An actor of other layers than Linear and ReLU (or of another
    form, as MAC-Flow's) uses its mode(), batched."""
    net = getattr(actor, "net", None)
    if net is None or not all(isinstance(layer, (nn.Linear, nn.ReLU)) for layer in net):
        out = actor.mode(obs, legal)
        return (out.argmax(-1) if actor.discrete else out).cpu().numpy()
    b, n, _ = obs.shape
    x = with_agent_ids(obs).view(b * n, 1, -1)
    for layer in actor.net:
        x = _linear(layer, x) if isinstance(layer, nn.Linear) else layer(x)
    x = x.view(b, n, -1)
    if actor.discrete:
        return x.masked_fill(~legal, ILLEGAL_LOGIT).argmax(-1).cpu().numpy()
    return torch.tanh(x).cpu().numpy()


def team_reward(rewards: np.ndarray) -> float:
    """The mean of the agents' rewards: float(np.mean(rewards)), the same value (a sum divided by the
    count, rounded once to the rewards' dtype) without np.mean's overhead."""
    return float(rewards.sum() / rewards.size)


@dataclass
class _Episode:
    actor: int
    episode: int
    ts: TimeStep
    steps: int = 0


@torch.no_grad()
def episode_returns(
    envs: Sequence[MultiAgentEnv], actors: Sequence[Actor], episodes: int, seeds: Sequence[int], device
) -> list[list[float]]:
    """Episode e of actor k, reset with seed seeds[k] + e, for every k and e: as many at once as there
    are envs (each starts when an env is free), one forward per actor per step. -> returns [K][E]."""
    spec = envs[0].spec
    queue = [(k, e) for k in range(len(actors)) for e in range(episodes)][::-1]
    returns = [[0.0] * episodes for _ in actors]
    running: dict[int, _Episode] = {}  # env index -> its episode
    while queue or running:
        for i, env in enumerate(envs):
            if i not in running and queue:
                k, e = queue.pop()
                running[i] = _Episode(k, e, env.reset(seed=seeds[k] + e))
        for k, actor in enumerate(actors):
            mine = [i for i, ep in running.items() if ep.actor == k]
            if not mine:
                continue
            obs = torch.as_tensor(np.stack([running[i].ts.obs for i in mine]), device=device)
            legal = torch.as_tensor(np.stack([running[i].ts.legal for i in mine]), device=device)
            for i, action in zip(mine, greedy_actions(actor, obs, legal), strict=True):
                ep = running[i]
                ep.ts, ep.steps = envs[i].step(action), ep.steps + 1
                returns[k][ep.episode] += team_reward(ep.ts.rewards)
                if ep.ts.last or ep.steps == spec.episode_limit:
                    del running[i]
    return returns


def return_stats(returns: Sequence[float], task: str | None = None) -> dict[str, float]:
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


def evaluate(env: MultiAgentEnv, actor: Actor, episodes: int, seed: int, device: torch.device, task: str | None = None) -> dict[str, float]:
    """`episodes` episodes of `actor` in `env`, one after another, seeded seed + episode."""
    (returns,) = episode_returns([env], [actor], episodes, [seed], device)
    return return_stats(returns, task)


def evaluate_many(
    envs: EvalEnvs | Callable[[], MultiAgentEnv],
    actors: Sequence[Actor],
    episodes: int,
    seeds: Sequence[int],
    device: torch.device,
    task: str | None = None,
) -> list[dict[str, float]]:
    """`evaluate(env, actors[k], episodes, seeds[k], ...)` for every k, all episodes stepping together
    in copies of the env (a pool kept by the caller, or made here from a make_env and closed)."""
    pool = envs if isinstance(envs, EvalEnvs) else EvalEnvs(envs)
    try:
        returns = episode_returns(pool.take(len(actors) * episodes), actors, episodes, seeds, device)
    finally:
        if pool is not envs:
            pool.close()
    return [return_stats(r, task) for r in returns]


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
