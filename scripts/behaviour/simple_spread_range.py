"""How far apart can simple_spread's tiers be? (issue 15) Team returns over 100 episodes of the
uniform random policy, of four snapshots of session 5's online training (noise 0.1, as the tiers
are built) and of a scripted near-optimal policy: every agent computes, from its own observation,
the assignment of agents to landmarks with the least total distance (all agents find the same
one) and steers to its landmark with a PD law. Run from the repository root:

    python scripts/behaviour/simple_spread_range.py  (from the repository root)
"""

from pathlib import Path

import numpy as np

from recipe.data.build import rollout
from recipe.data.steps import episode_stats
from recipe.evaluate import random_episode_return
from recipe.policy import load_policy
from recipe.tasks import get_task

EPISODES = 100


def main() -> None:
    env = get_task("simple_spread").make_env()
    rows = {"random": [random_episode_return(env, seed) for seed in range(EPISODES)]}
    for file in sorted(Path("results/behaviour").glob("simple_spread_snapshots/actor_*.pt")):
        steps = rollout(env, [([load_policy(file)[0]], [0.1], EPISODES, None)], seed=5)
        rows[f"online {file.stem}"] = list(episode_stats(steps["rewards"], steps["terminated"], steps["truncated"])[0])
    returns = []
    for seed in range(EPISODES):
        ts, total = env.reset(seed=1000 + seed), 0.0
        while True:
            ts = env.step(env.scripted_actions())  # recipe.envs.mpe.scripted_forces, as the version-2 tiers use it
            total += float(np.mean(ts.rewards))
            if ts.last:
                break
        returns.append(total)
    rows["scripted assignment + PD"] = returns
    for name, values in rows.items():
        print(f"{name:>28}: {np.mean(values):7.1f} +- {np.std(values):4.1f}")


if __name__ == "__main__":
    main()
