"""Environment steps per second (random legal policy) and the cost of one evaluation (10 episodes
with a paper-size 4 x 512 actor) per task. A benchmark, not a test.

    python benchmarks/env_speed.py [TASK ...] [--steps 3000]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch

from recipe.evaluate import evaluate, random_legal_actions
from recipe.nets import Actor
from recipe.tasks import get_task

DEFAULT_TASKS = ("two_step_game", "2ant", "3hopper", "6halfcheetah", "simple_spread", "simple_spread_discrete")


def steps_per_second(env, steps: int, seed: int = 0) -> float:
    rng = np.random.default_rng(seed)
    ts = env.reset(seed=seed)
    start = time.perf_counter()
    for i in range(steps):
        ts = env.step(random_legal_actions(ts.legal, env.spec.discrete, rng))
        if ts.last:
            ts = env.reset(seed=seed + i + 1)
    return steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("tasks", nargs="*", default=list(DEFAULT_TASKS))
    parser.add_argument("--steps", type=int, default=3000)
    args = parser.parse_args()
    for name in args.tasks:
        env = get_task(name).make_env()
        spec = env.spec
        rates = sorted(steps_per_second(env, args.steps, seed=s) for s in range(3))
        torch.manual_seed(0)
        actor = Actor(spec.obs_dim, spec.n_agents, spec.action_dim, spec.discrete, 512, 4)
        start = time.perf_counter()
        stats = evaluate(env, actor, episodes=10, seed=0, device=torch.device("cpu"), task=name)
        print(
            json.dumps(
                {
                    "task": name,
                    "random_steps_per_s": round(rates[1]),
                    "eval_10_episodes_s": round(time.perf_counter() - start, 3),
                    "eval_return_mean": stats["eval_return_mean"],
                    "threads": torch.get_num_threads(),
                }
            )
        )
        env.close()


if __name__ == "__main__":
    main()
