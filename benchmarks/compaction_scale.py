"""What a study's compactions cost in all, from one compaction timed at several store sizes.

A driver compacts every 256 commits (jobs/driver.py), so a study of N runs compacts N / 256 times,
each time merging 256 fresh runs into a store of n runs with a warm index. This builds real-format
stores of figure_main's cells at S seeds (benchmarks/store_scale.py's writer: parts of 1,024 runs,
256 fresh), warms the index as the driver's commits leave it, and times `ResultsStore.compact()`
in-process (CPU seconds, the median of `--repeats` copies) after committing the fresh runs again
through `ResultsStore.commit`, so that it merges the tables the commits wrote, as a running driver
does (`--from-disk`: it reads them back, as a driver resumed after a stop does); then it fits
cost = a + b * n and sums it over the compactions of a `--study`-run study. A benchmark, not a test.

    python benchmarks/compaction_scale.py [--seeds 8 32 128] [--study 262144]
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
from store_scale import SPEC, write_store  # beside this file (a script's folder is on its path)

from jobs.rows import Finished
from jobs.store import ResultsStore
from recipe.machine import cpu_name

EVERY = 256  # jobs.driver.Driver's compact_every (--every: another)


def recommit(store: ResultsStore) -> None:
    """Commit each fresh run again through the store's own write path, as the driver did: its
    compaction then merges the tables those commits wrote, reading none of them back."""
    for f in [f for f in store.files(store.runs_dir) if not f.name.startswith("part-")]:
        row = pq.read_table(f).to_pylist()[0]
        curves = pq.read_table(store.curves_dir / f.name).to_pylist()
        store.commit(Finished(row["run_id"], row, curves))


def one(seeds: int, curve_rows: int, repeats: int, committed: bool, every: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        spec = Path(tmp) / "scale.yaml"
        spec.write_text(SPEC.read_text().replace("name: figure_main", "name: scale").replace("seeds: 8", f"seeds: {seeds}"))
        pristine = Path(tmp) / "pristine"
        runs = write_store(pristine, spec, curve_rows, fresh=every)
        cpu, wall = [], []
        for _ in range(repeats):
            copy = Path(tmp) / "copy"
            shutil.copytree(pristine, copy)
            store = ResultsStore(copy)
            store.statuses()  # the index, as the study's earlier compactions left it (a copy's files are new to it)
            if committed:
                recommit(store)
            start, started = time.process_time(), time.perf_counter()
            merged = store.compact()
            cpu.append(time.process_time() - start)
            wall.append(time.perf_counter() - started)
            assert merged == {"runs": every, "curves": every}, merged
            shutil.rmtree(copy)
    cpu_s, wall_s = round(statistics.median(cpu), 3), round(statistics.median(wall), 3)
    return {"runs": runs, "committed_here": committed, "cpu_s": cpu_s, "wall_s": wall_s}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="*", default=[8, 32, 128], help="seeds per cell: 2,048 runs each")
    parser.add_argument("--curve-rows", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--study", type=int, default=262_144, help="the study whose compactions are summed")
    parser.add_argument("--every", type=int, default=EVERY, help="commits between compactions")
    parser.add_argument("--from-disk", action="store_true", help="read the fresh files back (a driver resumed after a stop)")
    args = parser.parse_args()
    rows = []
    for seeds in args.seeds:
        rows.append(one(seeds, args.curve_rows, args.repeats, committed=not args.from_disk, every=args.every))
        print(json.dumps(rows[-1]), flush=True)
    b, a = np.polyfit([r["runs"] for r in rows], [r["cpu_s"] for r in rows], 1)
    sizes = np.arange(1, args.study // args.every + 1) * args.every
    total = float(np.sum(a + b * sizes))
    print(f"\n{cpu_name()}; one compaction of {args.every} fresh runs: {a * 1e3:.0f} ms + {b * 1e9:.0f} ns per stored run (CPU)")
    print(f"a study of {args.study:,} runs compacts {len(sizes):,} times: about {total:.0f} CPU-s ({total / 60:.1f} CPU-min) in all")


if __name__ == "__main__":
    main()
