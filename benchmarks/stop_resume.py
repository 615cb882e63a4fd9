"""Issue 14's figures: a 272-run two-step spec on the embedded Ray, stopped once ~100 runs are
committed (SIGINT, SIGTERM, SIGTERM then SIGKILL, SIGKILL of the whole driver session), then
resumed with the same command; and two drivers started together on one results folder. Prints one
JSON line per case: runs committed at the stop, runs the resume trained, runs trained twice
(goal 0), runs with their curves (goal all), trainings by two drivers (goal = runs).

    python benchmarks/stop_resume.py [sigint sigterm sigterm+kill kill9 two] [--dir /tmp/stop_resume]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

from analysis.results import load
from jobs.store import ResultsStore

RUNS = 272
SPEC = (
    "name: s272\nfixed: {task: two_step_game, num_updates: 40, log_every: 20, eval_every: 40}\n"
    "grid: {decomposition: [mix, vdn], value_learning: [td, sarsa]}\nseeds: 68\n"
)
ENV = {**os.environ, "OMP_NUM_THREADS": "1"}


def _committed(root: Path) -> int:
    return len(ResultsStore(root).read_runs(["run_id"])) if (root / "runs").exists() else 0


def _driver(spec: Path, root: Path) -> subprocess.Popen:
    cmd = [shutil.which("recipe") or "recipe", "sweep", "run", str(spec), "--results", str(root), "--no-progress"]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV, start_new_session=True)


def stop_and_resume(kind: str, spec: Path, base: Path) -> dict:
    root = base / kind
    shutil.rmtree(root, ignore_errors=True)
    first = _driver(spec, root)
    while _committed(root) < 100:
        time.sleep(0.3)
    if kind in ("sigint", "sigterm", "sigterm+kill"):
        first.send_signal(signal.SIGINT if kind == "sigint" else signal.SIGTERM)
    if kind == "sigterm+kill":
        time.sleep(0.5)
    if kind in ("sigterm+kill", "kill9"):
        os.killpg(first.pid, signal.SIGKILL)
    first.communicate(timeout=600)
    at_stop = _committed(root)
    out, _ = _driver(spec, root).communicate(timeout=900)
    resumed = json.loads(out.strip().splitlines()[-1])
    results = load(root)
    return {
        "stop": kind,
        "exit_status": first.returncode,
        "committed_at_stop": at_stop,
        "resume_trained": resumed["ran"],
        "trained_twice": at_stop + resumed["ran"] - RUNS,
        "done": resumed["done"],
        "runs_with_curves": int(results.curves["run_id"].nunique()),
    }


def two_drivers(spec: Path, base: Path) -> dict:
    root = base / "two"
    shutil.rmtree(root, ignore_errors=True)
    drivers = [_driver(spec, root) for _ in range(2)]
    ran = [json.loads(d.communicate(timeout=900)[0].strip().splitlines()[-1])["ran"] for d in drivers]
    return {"two_drivers": ran, "trainings": sum(ran), "runs": _committed(root)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("cases", nargs="*", default=["sigint", "sigterm", "sigterm+kill", "kill9", "two"])
    parser.add_argument("--dir", default="/tmp/stop_resume")
    args = parser.parse_args()
    base = Path(args.dir)
    base.mkdir(parents=True, exist_ok=True)
    spec = base / "s272.yaml"
    spec.write_text(SPEC)
    for case in args.cases:
        print(json.dumps(two_drivers(spec, base) if case == "two" else stop_and_resume(case, spec, base)), flush=True)


if __name__ == "__main__":
    main()
