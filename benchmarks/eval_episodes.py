"""What evaluating over the paper's 10 episodes costs against the small studies' 3 (issue 37, item 5).

For each task, a pack of K seeded 2 x 64 actors (the study size; 2ant 2 x 128) is evaluated the way
a packed run evaluates (`evaluate_many` over one `EvalEnvs` pool, K x episodes copies stepping
together), with 3 and with 10 episodes, interleaved, the least of `repeats` tries, one thread.
Then, from a committed store that evaluated over 3 episodes (default results/design_space_10x), each
task's median run: its seconds, its evaluation's share of them, and what 10 episodes would make of
both (its eval_seconds scaled by the measured 10 / 3 ratio). Prints one JSON line. A benchmark, not a test.

    python benchmarks/eval_episodes.py [--tasks 6halfcheetah 2ant 3hopper] [--pack 16] [--repeats 2] [--store results/design_space_10x]
"""

from __future__ import annotations

import argparse
import json
import time

import torch


def seconds(task: str, pack: int, episodes: tuple[int, ...], repeats: int) -> dict[int, float]:
    from recipe.evaluate import EvalEnvs, evaluate_many
    from recipe.nets import Actor
    from recipe.tasks import get_task, study_size

    torch.set_num_threads(1)
    make_env = get_task(task).make_env
    pool = EvalEnvs(make_env)
    spec = make_env().spec
    hidden = study_size(task)["hidden_dim"]
    torch.manual_seed(0)
    actors = [Actor(spec.obs_dim, spec.n_agents, spec.action_dim, spec.discrete, hidden, 2) for _ in range(pack)]
    pool.take(pack * max(episodes))  # a run keeps its copies between evaluations
    best = {n: float("inf") for n in episodes}
    try:
        for _ in range(repeats):
            for n in episodes:
                start = time.perf_counter()
                evaluate_many(pool, actors, n, list(range(pack)), torch.device("cpu"))
                best[n] = min(best[n], time.perf_counter() - start)
    finally:
        pool.close()
    return best


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--tasks", nargs="+", default=["6halfcheetah", "2ant", "3hopper"])
    parser.add_argument("--pack", type=int, default=16)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--store", default="results/design_space_10x")
    args = parser.parse_args()
    from analysis.results import load

    runs = load(args.store).runs if args.store else None
    from recipe.machine import cpu

    out = {"cpu": cpu(), "pack": args.pack, "tasks": {}}  # the store's run seconds are the machine it ran on's
    for task in args.tasks:
        s = seconds(task, args.pack, (3, 10), args.repeats)
        row = {"eval_3_s": round(s[3], 2), "eval_10_s": round(s[10], 2), "ratio": round(s[10] / s[3], 2)}
        mine = runs[(runs["task"] == task) & (runs["eval_episodes"] == 3)] if runs is not None and "eval_seconds" in runs else None
        if mine is not None and len(mine):
            run_s, eval_s = float(mine["seconds"].median()), float(mine["eval_seconds"].median())
            at_10 = run_s - eval_s + eval_s * row["ratio"]
            row.update(
                run_s_at_3=round(run_s, 1),
                eval_share_at_3=round(eval_s / run_s, 3),
                run_s_at_10=round(at_10, 1),
                eval_share_at_10=round(eval_s * row["ratio"] / at_10, 3),
                run_cost_x=round(at_10 / run_s, 3),
            )
        out["tasks"][task] = row
    print(json.dumps(out))


if __name__ == "__main__":
    main()
