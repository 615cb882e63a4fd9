"""How a study's commands scale with its size: real-format stores of the paper's design grid
(sweeps/figure_main.yaml, 2,048 cells) at S seeds each (2,048 x S runs, `--curve-rows` rows per
run), laid out as a study leaves them (the driver's compactions: parts of 256 runs merged by tier,
plus 64 runs' fresh files), and each command timed as a user runs it, in a process of its own, with its
peak RSS (/usr/bin/time):

- `plan` (expanding the spec: the first command builds the run index), `status_first` (it
  expands the spec and keeps its plan: sweeps/run_table.py), `status` and `resume` (`sweep run`
  of the finished store: trains nothing) from the kept plan, `report` (sizes up to `--report-max`);
- `load runs` (`analysis.load`) and `load curves` (`.curves` of it, every column);
- `compact` (merging the 64 fresh runs, on a copy made before the resume compacts them).

`--checkout NAME=DIR` times the same commands with another checkout's code (a `git worktree` of an
older commit: its packages first on PYTHONPATH) on the same stores, in the same run; the default is
this checkout alone. A benchmark, not a test: one JSON line per size and checkout, then a table
with the growth exponents (the slope of log time over log runs), the CPU named.

    python benchmarks/store_scale.py [--seeds 1 8 32] [--curve-rows 100] [--checkout before=/tmp/old]
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from analysis.synthetic import write_synthetic_store
from jobs.store import ResultsStore
from recipe.machine import cpu_name
from sweeps.expand import iter_runs
from sweeps.spec import load_spec

REPO = Path(__file__).resolve().parent.parent
SPEC = REPO / "sweeps" / "figure_main.yaml"
EVERY = 256  # jobs.driver.Driver's compact_every
FRESH = 64
CHUNK = 65_536
CLI = "import sys; from recipe.cli import main; sys.exit(main(sys.argv[1:]))"
LOAD_RUNS = "import sys; from analysis import load; r = load(sys.argv[1]); print(len(r.runs))"
LOAD_CURVES = "import sys; from analysis import load; r = load(sys.argv[1]); print(len(r.runs), len(r.curves))"
COMPACT = "import sys; from jobs.store import ResultsStore; print(ResultsStore(sys.argv[1]).compact())"


def layout(chunk: Path, root: Path, name: str, fresh: int) -> None:
    """A synthetic store's one part per table (in `chunk`) moved into `root` as a driver's
    compactions leave it: parts of EVERY runs merged by tier (ResultsStore.compact, min_files=0:
    the tiers alone), then its last `fresh` runs as fresh files."""
    tables = {}
    for folder in ("runs", "curves"):
        (root / folder).mkdir(parents=True, exist_ok=True)
        table = tables[folder] = pq.read_table(chunk / folder / "part-synthetic.parquet").sort_by("run_id")
        ids, starts = np.unique(table.column("run_id").to_numpy(zero_copy_only=False), return_index=True)
        ends, cut = [*starts[1:], table.num_rows], len(ids) - fresh
        for k in range(0, cut, EVERY):
            a, b = starts[k], ends[min(k + EVERY, cut) - 1]
            pq.write_table(table.slice(a, b - a), root / folder / f"part-{name}-{k:08d}.parquet", write_page_checksum=True)
    ResultsStore(root).compact(min_files=0)
    for folder, table in tables.items():
        ids, starts = np.unique(table.column("run_id").to_numpy(zero_copy_only=False), return_index=True)
        ends, cut = [*starts[1:], table.num_rows], len(ids) - fresh
        for run_id, a, b in zip(ids[cut:], starts[cut:], ends[cut:], strict=True):
            pq.write_table(table.slice(a, b - a), root / folder / f"{run_id}.parquet", write_page_checksum=True)
    shutil.rmtree(chunk)


def write_store(root: Path, spec: Path, curve_rows: int, fresh: int = FRESH) -> int:
    """The spec's runs, finished, as a study leaves them: written CHUNK runs at a time (a million
    runs' rows at once would not fit in memory), the last `fresh` runs left uncompacted."""
    runs = iter_runs(load_spec(spec, max_runs=10**8))
    batch, count, k = list(itertools.islice(runs, CHUNK)), 0, 0
    while batch:
        following = list(itertools.islice(runs, CHUNK))
        write_synthetic_store(root / "chunk", batch, lambda cfg: 0.5, curve_rows=curve_rows)
        layout(root / "chunk", root, f"{k:04d}", 0 if following else fresh)
        count, k, batch = count + len(batch), k + 1, following
    return count


def timed(code: Path, args: list[str], timeout: float, plans: Path | str = "off") -> dict:
    """Seconds and peak RSS (GB) of one command in a process of its own, with `code`'s packages and
    `plans` as its cache of plans (sweeps/run_table.py; "off": it expands the spec)."""
    env = {**os.environ, "PYTHONPATH": str(code), "OMP_NUM_THREADS": "1", "RECIPE_PLAN_CACHE": str(plans)}
    cmd = ["/usr/bin/time", "-f", "%e %M", sys.executable, *args]
    start = time.perf_counter()
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env, cwd=code)
    except subprocess.TimeoutExpired:
        return {"s": None, "gb": None, "why": f"over {timeout:g} s"}
    wall = time.perf_counter() - start
    last = proc.stderr.strip().splitlines()[-1].split() if proc.stderr.strip() else []
    gb = int(last[-1]) / 1e6 if last and last[-1].isdigit() else None
    # sweep run exits 0, status 0, a killed process 137 (its last line says so)
    why = "" if proc.returncode in (0, 3) else f"exit {proc.returncode}: {(proc.stderr.strip().splitlines() or [''])[-2:]}"
    return {"s": round(wall, 2), "gb": round(gb, 2) if gb else None, **({"why": why} if why else {})}


def measure(seeds: int, curve_rows: int, checkouts: dict[str, Path], report_max: int, timeout: float) -> list[dict]:
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        spec = Path(tmp) / "scale.yaml"
        spec.write_text(SPEC.read_text().replace("name: figure_main", "name: scale").replace("seeds: 8", f"seeds: {seeds}"))
        pristine = Path(tmp) / "pristine"
        start = time.perf_counter()
        runs = write_store(pristine, spec, curve_rows)
        written = round(time.perf_counter() - start, 1)
        for name, code in checkouts.items():
            root = Path(tmp) / "store"
            shutil.copytree(pristine, root)
            copy = Path(tmp) / "to_compact"
            shutil.copytree(pristine, copy)
            row: dict = {"checkout": name, "runs": runs, "curve_rows": runs * curve_rows, "write_s": written}
            big = ["--max-runs", str(10**8)]
            plans = Path(tmp) / f"plans-{name}"
            status = ["-c", CLI, "sweep", "status", str(spec), "--results", str(root), "--json", *big]
            row["plan"] = timed(code, ["-c", CLI, "sweep", "plan", str(spec), "--results", str(root), "--json", *big], timeout)
            row["status_first"] = timed(code, status, timeout, plans)  # expands, and keeps the plan
            row["status"] = timed(code, status, timeout, plans)
            row["compact"] = timed(code, ["-c", COMPACT, str(copy)], timeout)
            shutil.rmtree(copy)
            resume = ["sweep", "run", str(spec), "--results", str(root), "--executor", "serial", "--no-progress", *big]
            row["resume"] = timed(code, ["-c", CLI, *resume], timeout, plans)
            row["load_runs"] = timed(code, ["-c", LOAD_RUNS, str(root)], timeout)
            row["load_curves"] = timed(code, ["-c", LOAD_CURVES, str(root)], timeout)
            if runs <= report_max:
                row["report"] = timed(code, ["-c", CLI, "report", str(root), "--out", str(Path(tmp) / "report")], timeout)
            shutil.rmtree(root)
            row["cpu"] = cpu_name()
            print(json.dumps(row), flush=True)
            out.append(row)
    return out


def table(rows: list[dict]) -> str:
    """Markdown: per checkout and command, seconds (peak GB) per size, and the growth exponent."""
    commands = [
        c
        for c in ("plan", "status_first", "status", "resume", "load_runs", "load_curves", "report", "compact")
        if any(c in r for r in rows)
    ]
    sizes = sorted({r["runs"] for r in rows})
    lines = ["| checkout | command | " + " | ".join(f"{n:,} runs" for n in sizes) + " | growth |", "|---" * (len(sizes) + 3) + "|"]
    for name in dict.fromkeys(r["checkout"] for r in rows):
        for c in commands:
            cells, points = [], []
            for n in sizes:
                m = next((r.get(c) for r in rows if r["checkout"] == name and r["runs"] == n), None)
                if not m or m["s"] is None:
                    cells.append(m["why"] if m else "-")
                    continue
                cells.append(f"{m['s']:.2f} s ({m['gb']:.2f} GB)" + (" failed" if "why" in m else ""))
                points.append((math.log(n), math.log(max(m["s"], 1e-3))))
            slope = np.polyfit(*zip(*points, strict=True), 1)[0] if len(points) > 1 else float("nan")
            lines.append(f"| {name} | {c} | " + " | ".join(cells) + f" | {slope:.2f} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="*", default=[1, 8, 32], help="seeds per cell: 2,048 runs each")
    parser.add_argument("--curve-rows", type=int, default=100)
    parser.add_argument("--checkout", action="append", default=[], metavar="NAME=DIR", help="also time another checkout's code")
    parser.add_argument("--report-max", type=int, default=70_000, help="the report only up to this many runs")
    parser.add_argument("--timeout", type=float, default=900)
    args = parser.parse_args()
    checkouts = {n: Path(d).resolve() for n, d in (c.split("=", 1) for c in args.checkout)} | {"now": REPO}
    rows = [r for s in args.seeds for r in measure(s, args.curve_rows, checkouts, args.report_max, args.timeout)]
    print(f"\n{cpu_name()}, {os.cpu_count()} CPUs; {args.curve_rows} curve rows per run\n")
    print(table(rows))


if __name__ == "__main__":
    main()
