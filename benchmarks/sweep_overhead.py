"""What the sweep machinery costs, beside the training it schedules. Prints one JSON object.

- `plan_seconds_full_store`: `recipe sweep plan sweeps/figure_main.yaml` against a store that holds
  all its 16,384 runs (synthetic rows with the real run_ids, compacted as `sweep run` leaves it),
  and `plan_seconds_fresh_files` against the same runs as one file each (before compaction).
- `ray_start_seconds` and `ray_overhead_per_run_seconds`: tiny two-step-game runs on the embedded
  Ray; overhead = (wall x concurrency - the runs' own training seconds) / runs.
- `serial_overhead_per_run_seconds` (`pack: 1`) and `serial_packed_overhead_per_run_seconds`
  (`pack: 16`): the same runs on the serial driver; overhead = (wall - the time inside
  `jobs.serial.execute`, which trains them) / runs: the driver's claims, commits and compactions.

    python benchmarks/sweep_overhead.py [--runs 64] [--skip-fresh] [--only plan ray serial]
"""

from __future__ import annotations

import argparse
import collections
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pyarrow.parquet as pq

ROOT = Path(__file__).resolve().parent.parent


def _plan_seconds(store: Path) -> float:
    spec = ROOT / "sweeps" / "figure_main.yaml"
    cmd = [sys.executable, "-m", "recipe.cli", "sweep", "plan", str(spec), "--results", str(store), "--json"]
    start = time.perf_counter()
    out = subprocess.run(cmd, capture_output=True, text=True, check=True)
    seconds = time.perf_counter() - start
    summary = json.loads(out.stdout.strip().splitlines()[-1])
    assert summary["done"] == 16384 and summary["missing"] == 0, summary
    return seconds


def _split(store: Path) -> None:
    """One file per run, as the store is before compaction."""
    for folder in ("runs", "curves"):
        part = next((store / folder).glob("part-*.parquet"))
        table = pq.read_table(part)
        ids = table.column("run_id").to_pylist()
        starts = {rid: i for i, rid in reversed(list(enumerate(ids)))}  # a run's rows are contiguous
        counts = collections.Counter(ids)
        for rid, i in starts.items():
            pq.write_table(table.slice(i, counts[rid]), store / folder / f"{rid}.parquet")
        part.unlink()


def plan_timings(skip_fresh: bool) -> dict[str, float]:
    from analysis.synthetic import write_synthetic_store
    from sweeps.expand import expand
    from sweeps.spec import load_spec

    runs = expand(load_spec(ROOT / "sweeps" / "figure_main.yaml"))
    with tempfile.TemporaryDirectory() as tmp:
        store = Path(tmp) / "store"
        write_synthetic_store(store, runs, lambda cfg: 0.5)
        out = {"plan_seconds_full_store": round(_plan_seconds(store), 2)}
        if not skip_fresh:
            _split(store)
            out["plan_seconds_fresh_files"] = round(_plan_seconds(store), 2)
    return out


def ray_overhead(n_runs: int) -> dict[str, float]:
    import ray

    from jobs.driver import run_grid
    from jobs.ray_executor import RayPool
    from jobs.store import ResultsStore
    from recipe.config import RunConfig

    configs = [RunConfig(task="two_step_game", num_updates=20, log_every=20, eval_every=20, seed=s) for s in range(n_runs)]
    with tempfile.TemporaryDirectory() as tmp:
        store = ResultsStore(Path(tmp) / "store")
        start = time.perf_counter()
        pool = RayPool(store.running_dir, cpus=1)
        started = time.perf_counter() - start
        run_grid(configs[:2], pool, store, progress=False)  # warm the workers (imports, first task)
        start = time.perf_counter()
        run_grid(configs[2:], pool, store, progress=False)
        wall = time.perf_counter() - start
        trained = store.read_runs(["run_id", "seconds"]).to_pandas().set_index("run_id")["seconds"]
        busy = sum(trained[c.run_id()] for c in configs[2:])
        capacity = pool.capacity
    ray.shutdown()
    n = n_runs - 2
    return {
        "ray_start_seconds": round(started, 2),
        "ray_runs": n,
        "ray_concurrency": capacity,
        "ray_wall_seconds": round(wall, 2),
        "ray_mean_run_seconds": round(busy / n, 3),
        "ray_overhead_per_run_seconds": round((wall * capacity - busy) / n, 3),
    }


def serial_overhead(n_runs: int, pack: int) -> float:
    import jobs.serial
    from jobs.driver import run_grid
    from jobs.store import ResultsStore
    from recipe.config import RunConfig

    inside, execute = [0.0], jobs.serial.execute

    def timed_execute(*args, **kwargs):
        start = time.perf_counter()
        try:
            return execute(*args, **kwargs)
        finally:
            inside[0] += time.perf_counter() - start

    jobs.serial.execute = timed_execute
    configs = [RunConfig(task="two_step_game", num_updates=20, log_every=20, eval_every=20, seed=s) for s in range(n_runs + 16)]
    with tempfile.TemporaryDirectory() as tmp:
        store = ResultsStore(Path(tmp) / "store")
        pool = jobs.serial.SerialPool()
        run_grid(configs[:16], pool, store, pack=pack, progress=False)  # the first runs pay the imports
        inside[0], start = 0.0, time.perf_counter()
        run_grid(configs[16:], pool, store, pack=pack, progress=False)
        wall = time.perf_counter() - start
    jobs.serial.execute = execute
    return round((wall - inside[0]) / n_runs, 4)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=64)
    parser.add_argument("--skip-fresh", action="store_true", help="skip timing plan against 16,384 one-run files")
    parser.add_argument("--only", choices=("plan", "ray", "serial"), nargs="*", default=["plan", "ray", "serial"], help="the parts timed")
    args = parser.parse_args()
    out = plan_timings(args.skip_fresh) if "plan" in args.only else {}
    out |= ray_overhead(args.runs) if "ray" in args.only else {}
    if "serial" in args.only:
        out |= {f"serial{'_packed' if pack > 1 else ''}_overhead_per_run_seconds": serial_overhead(args.runs, pack) for pack in (1, 16)}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
