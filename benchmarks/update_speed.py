"""Updates per second of one paper-size update (2ant-shaped: 2 agents, obs 63, action 4,
state 105; 4 x 512 MLPs; 32 x 20 transitions; mix + SVN, TD, BRAC). A benchmark, not a test.

    python benchmarks/update_speed.py [--updates 30] [--hidden-dim 512] [--hidden-layers 4]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch

from recipe.agent import Agent
from recipe.build import resolve_device
from recipe.config import RunConfig
from recipe.data.offline import OfflineData
from recipe.envs.base import EnvSpec

TWO_ANT = EnvSpec(n_agents=2, obs_dims=(63, 63), state_dim=105, action_dim=4, discrete=False, episode_limit=1000)


def random_data(spec: EnvSpec, steps: int, seed: int = 0) -> OfflineData:
    rng = np.random.default_rng(seed)
    n, o, a = spec.n_agents, spec.obs_dim, spec.action_dim
    terminated = np.zeros(steps, bool)
    terminated[999::1000] = True
    return OfflineData.from_steps(
        {
            "obs": rng.standard_normal((steps, n, o), dtype=np.float32),
            "state": rng.standard_normal((steps, spec.state_dim), dtype=np.float32),
            "actions": rng.uniform(-1, 1, (steps, n, a)).astype(np.float32),
            "legal": np.ones((steps, n, a), bool),
            "rewards": rng.standard_normal((steps, n), dtype=np.float32),
            "terminated": terminated,
            "truncated": np.zeros(steps, bool),
        }
    )


def measure(updates: int, warmup: int, **overrides) -> dict:
    cfg = RunConfig(task="two_step_game", **overrides)  # task only lends defaults; spec is 2ant's
    device = resolve_device(cfg.device)
    torch.manual_seed(cfg.seed)
    agent = Agent(cfg, TWO_ANT).to(device)
    data = random_data(TWO_ANT, 20_000).to(device)
    gen = torch.Generator(device=device).manual_seed(0)
    for _ in range(warmup):
        agent.update(data.sample(cfg.batch_sequences, cfg.sequence_length, gen))
    if device.type == "cuda":
        torch.cuda.synchronize()
    start = time.perf_counter()
    for _ in range(updates):
        metrics = agent.update(data.sample(cfg.batch_sequences, cfg.sequence_length, gen))
    metrics["loss"].item()  # wait for the device
    seconds = time.perf_counter() - start
    return {
        "updates_per_s": updates / seconds,
        "device": str(device),
        "threads": torch.get_num_threads(),
        **{
            k: getattr(cfg, k)
            for k in (
                "decomposition",
                "value_learning",
                "extraction",
                "normalization",
                "hidden_dim",
                "hidden_layers",
                "batch_sequences",
                "sequence_length",
            )
        },
    }


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--updates", type=int, default=30)
    parser.add_argument("--warmup", type=int, default=5)
    parser.add_argument("--hidden-dim", type=int, default=512)
    parser.add_argument("--hidden-layers", type=int, default=4)
    parser.add_argument("--device", default="auto")
    args = parser.parse_args()
    shape = dict(hidden_dim=args.hidden_dim, hidden_layers=args.hidden_layers, batch_sequences=32, sequence_length=20, device=args.device)
    for value_learning, extraction in (("td", "brac"), ("iql", "awr")):
        print(
            json.dumps(
                measure(args.updates, args.warmup, decomposition="mix", value_learning=value_learning, extraction=extraction, **shape)
            )
        )


if __name__ == "__main__":
    main()
