"""simple_spread's version-2 tiers (issue 28, item 5), written into recipe/data/policies/simple_spread/
tiers.json from one online training run. Run from the repository root, after that run:

    recipe train task=simple_spread mode=online decomposition=cen value_learning=td3 target_noise=0.2 \
      actor_every=2 extraction=brac alpha=0 normalization=none hidden_dim=128 hidden_layers=2 \
      batch_sequences=128 sequence_length=1 num_updates=25000 learning_starts=5000 log_every=1000 \
      eval_every=2500 eval_episodes=20 exploration_noise=0.1 policy_every=2500 policy_dir=DIR/snap \
      checkpoint_dir=DIR/ckpt checkpoint_every=5000 seed=0 --out DIR/rows.parquet
    python scripts/behaviour/simple_spread_v2.py DIR
    recipe data record simple_spread

- expert: the scripted controller (recipe.envs.mpe.scripted_forces: the assignment of least total
  distance, PD steering), the best policy measured here (results/behaviour/simple_spread_range.txt),
  at the tiers' usual noise 0.1;
- medium: the same controller at noise 2.75, which puts its mean return halfway (40-60% asked) from
  the random policy's to the expert's (measured over 400 episodes: MEDIUM_NOISE below);
- medium_replay: the online run's replay buffer recorded again (its random warm-up, then each
  snapshot for the environment steps it collected), a real replay that reaches about a third of
  the way (its best snapshot);
- medium_expert: expert and medium.
Version-1 checksums stay under `previous`, so stores trained on them read as stale, not as unknown.
"""

import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from recipe.data.build import rollout, tiers_of
from recipe.data.meta import POLICY_ROOT
from recipe.data.steps import episode_stats
from recipe.evaluate import random_episode_return
from recipe.tasks import get_task

TRANSITIONS = 100_000  # 4,000 episodes of 25 steps per expert / medium tier (version 1: 400 episodes)
EXPERT_NOISE, MEDIUM_NOISE, EPISODES = 0.1, 2.75, 400


def mean_return(env, noise: float) -> tuple[float, float]:
    steps = rollout(env, [(["scripted"], [noise], EPISODES, None)], seed=11)
    returns = episode_stats(steps["rewards"], steps["terminated"], steps["truncated"])[0]
    return float(np.mean(returns)), float(np.std(returns))


def main(run_dir: Path) -> None:
    table = pq.read_table(run_dir / "rows.parquet")
    config = json.loads(table.schema.metadata[b"recipe.config"])
    snapshots = sorted((run_dir / "snap").glob("actor_*.pt"))
    evals = {int(r["step"]): float(r["eval_return_mean"]) for r in table.to_pylist() if r.get("eval_return_mean") is not None}
    env = get_task("simple_spread").make_env()
    random = float(np.mean([random_episode_return(env, seed) for seed in range(EPISODES)]))
    expert, medium = mean_return(env, EXPERT_NOISE), mean_return(env, MEDIUM_NOISE)
    env.close()
    share = (medium[0] - random) / (expert[0] - random)
    if not 0.4 <= share <= 0.6:
        raise SystemExit(f"medium at noise {MEDIUM_NOISE} is {share:.0%} of the way from random to expert, not 40-60%")
    warmup, every = int(config["learning_starts"]), int(config["policy_every"])
    schedule = [["random", warmup]] + [[f.name, every] for f in snapshots]
    previous = tiers_of("simple_spread")
    out = POLICY_ROOT / "simple_spread"
    for old in out.glob("actor_*.pt"):  # version 1's: in git history
        old.unlink()
    for f in snapshots:
        shutil.copy(f, out / f.name)
    keys = ("task", "mode", "decomposition", "value_learning", "target_noise", "actor_every", "extraction", "alpha", "normalization",
            "hidden_dim", "hidden_layers", "batch_sequences", "sequence_length", "lr", "discount", "learning_starts",
            "exploration_noise", "policy_every", "buffer_capacity", "seed")  # fmt: skip
    spec = {
        "version": 2,
        "tiers": {
            "expert": {"policies": ["scripted"], "transitions": TRANSITIONS, "noise": EXPERT_NOISE},
            "medium": {"policies": ["scripted"], "transitions": TRANSITIONS, "noise": MEDIUM_NOISE},
            "medium_replay": {"schedule": schedule, "noise": float(config["exploration_noise"])},
        },
        "combined": {"medium_expert": ["expert", "medium"]},
        "selection": {
            "random_return": random,
            "scripted_return": {str(EXPERT_NOISE): expert, str(MEDIUM_NOISE): medium},  # mean, std over 400 episodes
            "medium_share": share,
            "eval_returns": {str(s): r for s, r in sorted(evals.items())},  # the online run's (its replay)
        },
        "training": {k: config[k] for k in keys if k in config},
        "previous": previous.get("previous", {}) | {str(previous.get("version", 1)): previous.get("checksums", {})},
    }
    (out / "tiers.json").write_text(json.dumps(spec, indent=1))
    print(json.dumps({"random": random, "expert": expert, "medium": medium, "share": share, "replay_snapshots": len(snapshots)}))


if __name__ == "__main__":
    main(Path(sys.argv[1]))
