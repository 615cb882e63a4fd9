"""Does precision=bf16 learn like fp32? Two checks, printed as JSON lines:

1. gradients at initialisation: the relative difference ||g_bf16 - g_fp32|| / ||g_fp32|| of one
   paper-size update's gradient (2ant-shaped, mix + SVN, TD + BRAC), per parameter group;
2. learning curves: the same runs (seeds 0..S-1) trained in fp32 and in bf16 (packed, so each
   precision is one task), and at every logged step the gap of the bf16 mean to the fp32 mean in
   units of the fp32 seed standard deviation (|gap| <= 2 reads "within seed noise").

    python -m benchmarks.bf16_curves [--task two_step_game] [--updates 2000] [--seeds 5] [key=value ...]   (from the repository root)
"""

from __future__ import annotations

import argparse
import json
import statistics

import torch

from recipe.agent import Agent
from recipe.cli.common import parse_overrides
from recipe.config import RunConfig
from recipe.packed import train_packed

CURVE_KEYS = ("td_loss_raw", "q_tot_mean", "actor_loss", "eval_return_mean")


def gradient_gap(seed: int = 0) -> dict[str, float]:
    from recipe.bench import SHAPES, config, random_data

    spec = SHAPES["2ant"]
    batch = random_data(spec, 5000).sample(32, 20, torch.Generator().manual_seed(seed))
    grads = {}
    for precision in ("fp32", "bf16"):
        torch.manual_seed(seed)
        agent = Agent(config("2ant", "4x512", "td", "brac", "cpu", precision=precision), spec)
        agent(batch)[0].backward()
        grads[precision] = {n: p.grad for n, p in agent.named_parameters() if p.grad is not None}
    out = {}
    for group in ("critic.utilities", "critic.mixer", "actor"):
        names = [n for n in grads["fp32"] if n.startswith(group)]
        diff = torch.sqrt(sum((grads["bf16"][n] - grads["fp32"][n]).pow(2).sum() for n in names))
        norm = torch.sqrt(sum(grads["fp32"][n].pow(2).sum() for n in names))
        out[group] = float(diff / norm)
    return out


def curves(base: dict, seeds: int) -> list[dict]:
    runs = {}
    for precision in ("fp32", "bf16"):
        configs = [RunConfig(**base, precision=precision, seed=s) for s in range(seeds)]
        runs[precision] = train_packed(configs)
    rows = []
    for i, row in enumerate(runs["fp32"][0].rows):
        out = {"step": row["step"]}
        for key in CURVE_KEYS:
            if key not in row:
                continue
            values = {p: [r.rows[i][key] for r in results if i < len(r.rows)] for p, results in runs.items()}
            mean32, mean16 = statistics.mean(values["fp32"]), statistics.mean(values["bf16"])
            std = statistics.stdev(values["fp32"]) if len(values["fp32"]) > 1 else float("nan")
            gap = (mean16 - mean32) / std if std > 0 else (0.0 if mean16 == mean32 else float("inf"))
            out[key] = {"fp32": mean32, "bf16": mean16, "fp32_std": std, "gap_in_std": gap}
        rows.append(out)
    for p, results in runs.items():
        print(
            json.dumps(
                {"precision": p, "statuses": [r.status for r in results], "updates_per_second": results[0].summary()["updates_per_second"]}
            )
        )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--task", default="two_step_game")
    parser.add_argument("--updates", type=int, default=2000)
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--skip-gradients", action="store_true")
    parser.add_argument("overrides", nargs="*", metavar="key=value")
    args = parser.parse_args()
    if not args.skip_gradients:
        print(json.dumps({"gradient_relative_difference_at_init": gradient_gap()}))
    base = {"task": args.task, "num_updates": args.updates, "device": "cpu", **parse_overrides(args.overrides)}
    base.setdefault("log_every", max(1, args.updates // 10))
    base.setdefault("eval_every", max(1, args.updates // 5))
    worst = 0.0
    for row in curves(base, args.seeds):
        print(json.dumps(row))
        worst = max([worst] + [abs(v["gap_in_std"]) for k, v in row.items() if k != "step"])
    print(json.dumps({"worst_gap_in_fp32_seed_std": worst, "within_seed_noise": worst <= 2.0}))


if __name__ == "__main__":
    main()
