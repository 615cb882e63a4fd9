"""How far a committed store's runs move when trained again: the same run ids, and the largest
relative difference of any logged number (losses, Q statistics, evaluations) between two trainings
of each run: the stored curves (trained on whatever CPU recorded them) and fresh ones here, under
this CPU's kernels or forced kernels of an older CPU kind, and between each pair of those.

    python benchmarks/cross_cpu.py results/quick --settings native sse4_2 native:2

A setting is `<isa>[:<threads>]`. `sse4_2` sets ATEN_CPU_CAPABILITY=default and
MKL_ENABLE_INSTRUCTIONS=SSE4_2 for the child that trains, so its matrix products and elementwise
kernels take another CPU kind's code path. One JSON line per pair: how many run ids matched, how many
runs were bit-identical, the largest relative difference over all curves (and the key it was in)
and over the evaluations' returns. Relative: |a - b| / max(|a|, |b|), for |a|, |b| > 1e-6.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import pandas as pd

ISA = {"native": {}, "sse4_2": {"ATEN_CPU_CAPABILITY": "default", "MKL_ENABLE_INSTRUCTIONS": "SSE4_2"}}
MEASURED = ("updates_per_second", "eval_seconds", "seconds")  # timings differ between any two trainings


def _child(store: str, limit: int, out: str) -> None:
    """Train the store's first `limit` ok runs again; their rows to `out` (Parquet)."""
    import torch

    from analysis.results import load
    from recipe.config import RunConfig
    from recipe.machine import cpu_name
    from recipe.train import train

    runs = load(store).ok.sort_values("run_id").head(limit)
    rows, same = [], 0
    for _, row in runs.iterrows():
        cfg = RunConfig(**{k: row[k] for k in RunConfig.model_fields if k in row and k != "checkpoint_dir"})
        same += cfg.run_id() == row["run_id"]
        rows += [{"run_id": row["run_id"], **r} for r in train(cfg).rows]
    pd.DataFrame(rows).to_parquet(out)
    print(json.dumps({"cpu": cpu_name(), "capability": torch.backends.cpu.get_cpu_capability(), "same_run_id": same}))


def _compare(a: pd.DataFrame, b: pd.DataFrame) -> dict:
    keys = ["run_id", "step"]
    both = a.merge(b, on=keys, suffixes=("_a", "_b"))
    assert len(both) == len(a) == len(b), "the two trainings logged different steps"
    worst, worst_key, per_run = 0.0, "", {}
    for col in (c[:-2] for c in both if c.endswith("_a")):
        x, y = both[f"{col}_a"], both[f"{col}_b"]
        if col in MEASURED or not (pd.api.types.is_float_dtype(x) and pd.api.types.is_float_dtype(y)):
            continue
        scale = pd.concat([x.abs(), y.abs()], axis=1).max(axis=1)
        rel = ((x - y).abs() / scale).where(scale > 1e-6, 0.0).fillna(0.0)
        for run, r in rel.groupby(both["run_id"]).max().items():
            per_run[run] = max(per_run.get(run, 0.0), r)
        if rel.max() > worst:
            worst, worst_key = float(rel.max()), col
    evals = both.dropna(subset=["eval_return_mean_a"])
    x, y = evals["eval_return_mean_a"], evals["eval_return_mean_b"]
    eval_rel = float(((x - y).abs() / x.abs().clip(lower=1e-6)).max())
    identical = sum(v == 0.0 for v in per_run.values())
    return {"runs": len(per_run), "bit_identical_runs": identical, "max_relative": worst, "in": worst_key, "max_relative_eval": eval_rel}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("store")
    parser.add_argument("--settings", nargs="+", default=["native", "sse4_2"], help="<isa>[:<threads>], isa one of " + ", ".join(ISA))
    parser.add_argument("--limit", type=int, default=16)
    parser.add_argument("--child", metavar="OUT", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        _child(args.store, args.limit, args.child)
        return
    from analysis.results import load

    stored = load(args.store)
    ids = stored.ok.sort_values("run_id").head(args.limit)["run_id"]
    trainings = {"stored": stored.curves[stored.curves["run_id"].isin(ids)]}
    with tempfile.TemporaryDirectory() as tmp:
        for setting in args.settings:
            isa, _, threads = setting.partition(":")
            env = {**os.environ, **ISA[isa], "OMP_NUM_THREADS": threads or "1"}
            out = str(Path(tmp) / f"{setting}.parquet")
            cmd = [sys.executable, __file__, args.store, "--limit", str(args.limit), "--child", out]
            info = json.loads(subprocess.run(cmd, env=env, capture_output=True, text=True, check=True).stdout.strip().splitlines()[-1])
            print(json.dumps({"setting": setting, **info}), flush=True)
            trainings[setting] = pd.read_parquet(out)
    for (name_a, a), (name_b, b) in itertools.combinations(trainings.items(), 2):
        columns = [c for c in a if c in b]
        print(json.dumps({"store": args.store, "pair": f"{name_a} vs {name_b}", **_compare(a[columns], b[columns])}))


if __name__ == "__main__":
    main()
