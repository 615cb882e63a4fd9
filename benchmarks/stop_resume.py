"""Issue 14's figures: a 272-run two-step spec on the embedded Ray, stopped once ~100 runs are
committed (SIGINT, SIGTERM, SIGTERM then SIGKILL, SIGKILL of the whole driver session), then
resumed with the same command; two drivers started together on one results folder; and `long`, a
20,000-update run killed past halfway and resumed from its default checkpoint. Prints one
JSON line per case: runs committed at the stop, runs the resume trained, runs trained twice
(goal 0), runs with their curves (goal all), trainings by two drivers (goal = runs).

    python benchmarks/stop_resume.py [sigint sigterm sigterm+kill kill9 two long] [--dir /tmp/stop_resume]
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


LONG = "name: long\nfixed: {task: two_step_game, num_updates: 20000, log_every: 1000, eval_every: 10000}\n"


def long_run(base: Path) -> dict:
    """One 20,000-update run (checkpointed by default every 2,000, into <results>/.checkpoints),
    its driver killed with SIGKILL halfway between two checkpoints past 50%, then resumed: the
    updates redone are those since the last checkpoint (goal: at most one interval)."""
    import torch

    root, spec = base / "long", base / "long.yaml"
    shutil.rmtree(root, ignore_errors=True)
    spec.write_text(LONG)
    start = time.perf_counter()
    first = _driver(spec, root)
    seen: list[tuple[float, int]] = []  # (when, checkpoint step) as each checkpoint lands
    while first.poll() is None and (not seen or seen[-1][1] < 10_000):
        for f in (root / ".checkpoints").glob("*.pt"):
            try:
                step = int(torch.load(f, weights_only=True)["step"])
            except Exception:  # noqa: BLE001 - replaced while being read: look again
                continue
            if not seen or step != seen[-1][1]:
                seen.append((time.perf_counter(), step))
        time.sleep(0.05)
    (t1, s1), (t0, s0) = seen[-1], seen[-2]
    rate = (s1 - s0) / (t1 - t0)  # updates per second, from the last two checkpoints
    time.sleep(0.5 * (s1 - s0) / rate)  # halfway to the next one
    reached = s1 + int(rate * (time.perf_counter() - t1))
    os.killpg(first.pid, signal.SIGKILL)
    first.communicate(timeout=60)
    out, _ = _driver(spec, root).communicate(timeout=1800)
    resumed = json.loads(out.strip().splitlines()[-1])
    return {
        "stop": "long run, kill -9 past 50%",
        "updates": 20_000,
        "checkpoint_interval": s1 - s0,
        "last_checkpoint": s1,
        "updates_reached_at_kill": reached,
        "updates_redone": reached - s1,
        "resumed_status_ok": resumed["ok"] == 1 and resumed["done"] == 1,
        "wall_s": round(time.perf_counter() - start, 1),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("cases", nargs="*", default=["sigint", "sigterm", "sigterm+kill", "kill9", "two", "long"])
    parser.add_argument("--dir", default="/tmp/stop_resume")
    args = parser.parse_args()
    base = Path(args.dir)
    base.mkdir(parents=True, exist_ok=True)
    spec = base / "s272.yaml"
    spec.write_text(SPEC)
    for case in args.cases:
        if case == "long":
            print(json.dumps(long_run(base)), flush=True)
            continue
        print(json.dumps(two_drivers(spec, base) if case == "two" else stop_and_resume(case, spec, base)), flush=True)


if __name__ == "__main__":
    main()
