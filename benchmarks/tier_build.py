"""How fast a tier builds, and where its time goes: `recipe data build` of a prefix of a tier into a
temporary cache, timed, with the seconds inside the environment's step and reset and inside the
behaviour policy's forward (one process), then the same build by each `--workers` count of
processes (recipe/data/parallel.py), with its speed-up and whether its checksum is the same.
A benchmark, not a test.

    python benchmarks/tier_build.py [TASK/QUALITY ...] [--size 20000] [--workers 2]

Prints one line per tier and a JSON line last; the CPU is named in both.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from unittest import mock

from recipe.machine import cpu_name

DEFAULT = ("2ant/expert", "6halfcheetah/medium", "3hopper/medium")


def parallel_build(task: str, quality: str, size: int, workers: int) -> tuple[float, str]:
    from recipe.data import build as builder
    from recipe.data.store import load_meta
    from recipe.tasks import get_task

    with tempfile.TemporaryDirectory() as cache, mock.patch.dict(os.environ, {"RECIPE_DATA_DIR": cache}):
        start = time.perf_counter()
        path = builder.build(task, quality, get_task(task).make_env, size=size, workers=workers)
        return time.perf_counter() - start, load_meta(path)["checksum"]


def timed_build(task: str, quality: str, size: int) -> dict:
    from recipe.data import build as builder
    from recipe.nets import Actor
    from recipe.tasks import get_task

    spent = {"env": 0.0, "policy": 0.0}

    def clocked(fn, key):
        def inner(*args, **kwargs):
            start = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                spent[key] += time.perf_counter() - start

        return inner

    make_env = get_task(task).make_env

    def make_clocked_env():
        env = make_env()
        env.step, env.reset = clocked(env.step, "env"), clocked(env.reset, "env")
        return env

    with tempfile.TemporaryDirectory() as cache, mock.patch.dict(os.environ, {"RECIPE_DATA_DIR": cache}):
        with mock.patch.object(Actor, "mode", clocked(Actor.mode, "policy")):
            start = time.perf_counter()
            path = builder.build(task, quality, make_clocked_env, size=size)
            seconds = time.perf_counter() - start
            from recipe.data.store import load_meta

            meta = load_meta(path)
    return {
        "checksum": meta["checksum"],
        "tier": f"{task}/{quality}",
        "transitions": meta["transitions"],
        "seconds": round(seconds, 2),
        "steps_per_s": round(meta["transitions"] / seconds),
        "env_share": round(spent["env"] / seconds, 3),
        "policy_share": round(spent["policy"] / seconds, 3),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("tiers", nargs="*", default=DEFAULT)
    parser.add_argument("--size", type=int, default=20_000, help="transitions per tier (the full tier's first episodes; 0: full size)")
    parser.add_argument("--workers", type=int, nargs="*", default=[2], help="process counts to time against one")
    args = parser.parse_args()
    out = {"cpu": cpu_name(), "tiers": []}
    for tier in args.tiers:
        task, quality = tier.split("/")
        r = timed_build(task, quality, args.size)
        out["tiers"].append(r)
        print(
            f"{r['tier']}: {r['transitions']:,} transitions in {r['seconds']:.1f} s ({r['steps_per_s']:,} steps/s); "
            f"environment {r['env_share']:.0%}, policy forward {r['policy_share']:.0%} ({out['cpu']})",
            flush=True,
        )
        for workers in args.workers:
            seconds, checksum = parallel_build(task, quality, args.size, workers)
            same, speedup = checksum == r["checksum"], r["seconds"] / seconds
            r[f"workers_{workers}"] = {"seconds": round(seconds, 2), "speedup": round(speedup, 2), "same_checksum": same}
            print(f"  {workers} workers: {seconds:.1f} s, {speedup:.2f}x, same checksum: {same}", flush=True)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
