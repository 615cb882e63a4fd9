"""What a study's compactions cost in all: one driver's whole study, committed and compacted.

A driver holds one ResultsStore for the study, commits each finished run through it and compacts
every 256 commits (jobs/driver.py), merging the fresh files into a part and then parts of one tier
into one (jobs/store.py, `_merge_tiers`). This does the same for `--runs` runs of the real format
(figure_main's first run as a template: its runs row and `--curve-rows` curve rows, each copy under
its own run id) and sums the CPU seconds of the compactions alone (the commits are timed apart),
printing a line at each doubling, then the total, the costliest compaction and the parts left.
A benchmark, not a test.

    python benchmarks/compaction_scale.py [--runs 262144] [--every 256] [--curve-rows 100]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import tempfile
import time
from pathlib import Path

import pyarrow.parquet as pq
from store_scale import SPEC  # beside this file (a script's folder is on its path)

from analysis.synthetic import write_synthetic_store
from jobs.rows import Finished
from jobs.store import ResultsStore
from recipe.machine import cpu_name
from sweeps.expand import iter_runs
from sweeps.spec import load_spec

EVERY = 256  # jobs.driver.Driver's compact_every (--every: another)


def template(root: Path, curve_rows: int) -> tuple[dict, list[dict]]:
    """One real-format run: figure_main's first, its runs row and its curve rows."""
    write_synthetic_store(root, [next(iter_runs(load_spec(SPEC)))], lambda cfg: 0.5, curve_rows=curve_rows)
    row = pq.read_table(root / "runs" / "part-synthetic.parquet").to_pylist()[0]
    return row, pq.read_table(root / "curves" / "part-synthetic.parquet").to_pylist()


def study(runs: int, every: int, curve_rows: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        row, curves = template(Path(tmp) / "template", curve_rows)
        store = ResultsStore(Path(tmp) / "store")
        commit_cpu, compact_cpu, worst, start = 0.0, 0.0, 0.0, time.perf_counter()
        for i in range(runs):
            run_id = hashlib.sha256(str(i).encode()).hexdigest()[:16]
            finished = Finished(run_id, {**row, "run_id": run_id}, [{**r, "run_id": run_id} for r in curves])
            t = time.process_time()
            store.commit(finished)
            commit_cpu += time.process_time() - t
            if (i + 1) % every == 0:
                t = time.process_time()
                store.compact()
                took = time.process_time() - t
                compact_cpu, worst = compact_cpu + took, max(worst, took)
                if ((i + 1) // every) & ((i + 1) // every - 1) == 0:  # at each doubling
                    line = {"runs": i + 1, "compactions_cpu_s": round(compact_cpu, 1), "commits_cpu_s": round(commit_cpu, 1)}
                    print(json.dumps({**line, "wall_s": round(time.perf_counter() - start)}), flush=True)
        parts = {name: len(store.files(store.root / name)) for name in ("runs", "curves")}
    return {"runs": runs, "every": every, "compactions_cpu_s": round(compact_cpu, 1), "worst_s": round(worst, 2), "parts": parts}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=262_144)
    parser.add_argument("--every", type=int, default=EVERY, help="commits between compactions")
    parser.add_argument("--curve-rows", type=int, default=100)
    args = parser.parse_args()
    out = study(args.runs, args.every, args.curve_rows)
    print(json.dumps(out))
    print(f"\n{cpu_name()}; a study of {args.runs:,} runs compacting every {args.every}: {out['compactions_cpu_s']:.0f} CPU-s")
    print(f"({out['compactions_cpu_s'] / 60:.1f} CPU-min) in all, the costliest {out['worst_s']:.2f} s; parts left: {out['parts']}")


if __name__ == "__main__":
    main()
