"""`recipe sweep run / status / plan / compact`: a study from its YAML spec, resumed where it stopped."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def _say_stale(changed: dict[str, str]) -> None:
    from sweeps.plan import stale_reasons

    for why, n in stale_reasons(changed).items():
        print(f"  stale  {n} run{'s' * (n != 1)}: {why}", file=sys.stderr)


def _say_failures(failures: list[dict], total: int) -> None:
    for f in failures:
        print(f"  {f['status']:<6} {f['run_id']}: {f['error']}", file=sys.stderr)
    if total > len(failures):
        print(f"  ... and {total - len(failures)} more (recipe sweep status SPEC --json lists them)", file=sys.stderr)


def _terminate_as_interrupt(signum, frame) -> None:
    raise KeyboardInterrupt  # SIGTERM (a scheduler's stop) takes Ctrl-C's path: in-flight runs dropped, the store compacted


def _tracked(cfg, store, track: str, project: str):
    """A sweep's live logs go under its store (--track turns them on; `tracking` in a spec too), W&B's
    in the project of the study's name."""
    from recipe.tracking import FOLDERS, tracked

    return tracked(cfg, cfg.tracking_dir or store.root / FOLDERS.get(track or cfg.tracking, "tensorboard"), track, project)


def _adaptive_rounds(args, spec, store, pool, todo, retried, wanted) -> dict:
    """Adaptive seeds: train `todo`, then what the store's results call for next, round by round (analysis.adaptive)."""
    from analysis.adaptive import run_rounds
    from analysis.study import load_study, study_states
    from jobs.driver import run_grid

    again = {"ids": retried}

    def next_round(tried: set[str]) -> list:
        runs = load_study(args.spec, args.results, args.max_runs)[1]
        states = study_states(spec, runs, store)[0]
        # a failed run is retried once per call (--retry-failed): a run failing every time must not loop
        batch = [r for r in runs if states[r.run_id()] == "missing" or (states[r.run_id()] in wanted and r.run_id() not in tried)]
        again["ids"] = frozenset(r.run_id() for r in batch if states[r.run_id()] != "missing")
        return [_tracked(r, store, args.track, spec.name) for r in batch]

    def train(batch: list) -> dict:
        return run_grid(batch, pool, store, pack=spec.pack, progress=not args.no_progress, retry=again["ids"])

    return run_rounds(todo, train, next_round)


def _refuse_stale(spec, changed: dict[str, str], rerun_stale: bool, resume: list[str]) -> bool:
    """Whether stored runs on changed data stop the sweep before it trains anything (saying why)."""
    import shlex

    if not rerun_stale:  # training on would mix two datasets' results under one name
        print(f"{spec.name}: {len(changed)} stored runs trained on a dataset that has since changed:", file=sys.stderr)
        _say_stale(changed)
        print(f"  nothing was run; `{shlex.join([*resume, '--rerun-stale'])}` trains them again on today's data", file=sys.stderr)
        return True
    if spec.search:
        print(f"{spec.name}: a search's trials were told their values on the old data; start it again in a new --results", file=sys.stderr)
        return True
    return False


def _pool(args: argparse.Namespace, spec, store, needed: bool) -> tuple:
    """The pool the runs go to (None where nothing is to run), or why none can hold a run."""
    from jobs.driver import make_pool
    from jobs.ray_executor import Infeasible

    if not needed:
        return None, ""
    try:
        return make_pool(args.executor, spec.resources, store, args.address, args.max_concurrent), ""
    except Infeasible as exc:  # Ray would queue the runs forever, saying nothing
        return None, str(exc)


def _refused_store(root: Path, todo: list) -> str:
    """Why the store under `root` cannot take this sweep ("" if it can): imported from marl-eval (its
    rows another trainer's), or it could not be compacted, or with runs `todo` committed (a store
    with nothing to run may be read-only). Checked before training any."""
    import tempfile

    from analysis.marl_eval import imported_source

    if source := imported_source(root):
        return f"{root} is imported from the marl-eval file {source}; give it its own --results"
    lock = root / ".lock"
    if lock.is_dir():
        return f"{lock} is a directory where the store keeps its lock file; remove it"
    if not todo:
        return ""
    try:
        root.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=root, prefix=".probe-"):
            pass
    except OSError as exc:
        return f"cannot write the results folder {root} ({exc.strerror or exc})"
    return ""


def _results_folder(text: str) -> str:
    """argparse type of --results: a folder name, not an empty string (leave it out for results/<spec name>)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("empty; give a folder, or leave --results out for results/<spec name>")
    return text


def _preflight(args: argparse.Namespace, store, todo: list) -> str:
    """Why the study must not start ('' when it may: a store it must not write); then, once per
    dataset, what is missing here (its runs fail with it, stored, and `--retry-failed` reruns them
    once it is there; the others run), and the built tiers it needs are built. On a cluster the
    workers' disks are their own: neither datasets nor tiers are looked at here."""
    import os

    from jobs.driver import build_tiers, dataset_problems

    if refusal := _refused_store(store.root, todo):
        return refusal
    if not todo or not (args.executor == "serial" or not (args.address or os.environ.get("RAY_ADDRESS"))):
        return ""
    for problem in dataset_problems(todo):
        print(f"recipe sweep run: warning: {problem}: they will fail with it", file=sys.stderr)
    build_tiers(todo)
    return ""


def cmd_sweep_run(args: argparse.Namespace) -> int:
    """Run what is missing (with --retry-failed, also what failed or was lost; with --rerun-stale,
    what finished on a dataset that has changed since, else exit 2 before running anything); exit 3
    if the study has failed or lost runs, 130 if interrupted."""
    import errno
    import shlex
    import shutil
    import signal

    from analysis.adaptive import is_adaptive
    from analysis.study import load_study, study_states
    from jobs.driver import run_grid
    from sweeps.plan import failures

    spec, runs, store = load_study(args.spec, args.results, args.max_runs)
    states, before, changed = study_states(spec, runs, store)
    resume = ["recipe", "sweep", "run", args.spec, "--results", str(store.root)]  # the command that finishes the study
    resume += ["--executor", "serial"] if args.executor == "serial" else []
    if changed and _refuse_stale(spec, changed, args.rerun_stale, resume):
        return 2
    wanted = ("missing", "failed", "lost") if args.retry_failed else ("missing",)
    wanted += ("stale",) if args.rerun_stale else ()
    todo = [_tracked(r, store, args.track, spec.name) for r in runs if states[r.run_id()] in wanted]
    kind = f"search of {spec.search.trials} trials per cell" if spec.search else f"{len(runs)} runs"
    kind += " so far (seeds {min}..{max} per configuration until resolved)".format(**vars(spec.seeds)) if is_adaptive(spec) else ""
    retried = frozenset(r.run_id() for r in todo if states[r.run_id()] != "missing")
    note = f" (of them {len(retried)} failed, lost or stale, run again)" if retried else ""
    print(f"{spec.name}: {kind}, {before['done']} done, {len(todo)} to run{note} -> {store.root}", file=sys.stderr)
    counts: dict = {}
    if refusal := _preflight(args, store, todo):  # before any tier is built or run trained
        print(f"recipe sweep run: {refusal}", file=sys.stderr)
        return 2
    pool, refused = _pool(args, spec, store, needed=bool(todo or (spec.search and before["missing"])))
    if refused:
        print(f"recipe sweep run: {args.spec}: {refused}", file=sys.stderr)
        return 2
    signal.signal(signal.SIGTERM, _terminate_as_interrupt)  # after Ray's start, which installs a handler of its own
    try:
        if pool is None:
            store.compact()  # nothing to run: still merge what an earlier, stopped driver left
        elif spec.search:
            from jobs.search import run_search

            counts = run_search(spec, pool, store, progress=not args.no_progress, track=args.track)
        elif is_adaptive(spec):
            counts = _adaptive_rounds(args, spec, store, pool, todo, retried, wanted)
        else:
            counts = run_grid(todo, pool, store, pack=spec.pack, progress=not args.no_progress, retry=retried)
    except KeyboardInterrupt:
        print(f"\n{spec.name}: interrupted; committed runs are kept, `{shlex.join(resume)}` resumes", file=sys.stderr)
        return 130
    except OSError as exc:
        if exc.errno != errno.ENOSPC:
            raise
        free = shutil.disk_usage(store.root).free
        print(
            f"\n{spec.name}: no space left on the device of {store.root} ({free / 1e6:.1f} MB free; a run commits about "
            f"{store.bytes_per_run() / 1e3:.0f} KB); committed runs are kept: free some space, then `{shlex.join(resume)}` resumes",
            file=sys.stderr,
        )
        return 1
    runs = load_study(args.spec, args.results, args.max_runs)[1] if spec.search or is_adaptive(spec) else runs
    states, after, _ = study_states(spec, runs, store)
    ran = sum(counts.get(k, 0) for k in ("ok", "diverged", "failed", "lost"))
    print(
        f"{spec.name}: ran {ran} ({counts.get('ok', 0)} ok, {counts.get('diverged', 0)} diverged, {counts.get('failed', 0)} failed, "
        f"{counts.get('lost', 0)} lost) in {counts.get('seconds', 0)} s; store: {after['done']} done, {after['diverged']} diverged, "
        f"{after['failed']} failed, {after['lost']} lost, {after['missing']} missing",
        file=sys.stderr,
    )
    failed_runs = failures(store, states)
    _say_failures(failed_runs, after["failed"] + after["lost"])
    if failed_runs:
        print(f"  fix the cause, then `{shlex.join([*resume, '--retry-failed'])}`", file=sys.stderr)
    print(json.dumps({"name": spec.name, "ran": ran, **counts, **after, "failures": failed_runs}))
    return 3 if failed_runs else 0


def cmd_sweep_compact(args: argparse.Namespace) -> int:
    from jobs.store import ResultsStore

    store = ResultsStore(args.results)
    if not store.runs_dir.is_dir():
        print(f"recipe sweep compact: {args.results}: no results store (no runs/ folder)", file=sys.stderr)
        return 2
    merged = store.compact(min_files=1, merge_parts=args.all)
    print(json.dumps({"results": str(store.root), "merged_files": merged, "files": {k: len(store.files(store.root / k)) for k in merged}}))
    return 0


def cmd_sweep_status(args: argparse.Namespace) -> int:
    """Completion per factor: for every value of every axis, how many of its runs are done."""
    from collections import Counter

    from analysis import adaptive
    from analysis.study import load_study, study_states
    from recipe.checkpoints import checkpointed_runs
    from sweeps.plan import axis_values, failures, planned, stale_reasons

    spec, runs, store = load_study(args.spec, args.results, args.max_runs)
    states, totals, changed = study_states(spec, runs, store)
    # mid-way runs of this spec (a finished run's checkpoint is gone: the rows hold it)
    partial = {k: v for k, v in checkpointed_runs(store.root / ".checkpoints").items() if states.get(k) not in (None, "done", "diverged")}
    length = {r.run_id(): r.num_updates for r in runs}
    matrix: dict[str, dict[str, dict[str, int]]] = {}
    for key, values in axis_values(spec, runs).items():
        for r, value in zip(runs, values, strict=True):
            cell = matrix.setdefault(key, {}).setdefault(value, {"done": 0, "total": 0})
            cell["total"] += 1
            cell["done"] += states[r.run_id()] == "done"
    failed_runs = failures(store, states, most=10**9)
    if args.json:
        summary = {
            "name": spec.name,
            "total": planned(spec, runs),
            **totals,
            "stale_reasons": stale_reasons(changed),
            "checkpointed": partial,
        }
        summary.update({"adaptive": adaptive.summary(spec, store)} if adaptive.is_adaptive(spec) else {})
        print(json.dumps({**summary, "matrix": matrix, "failures": failed_runs}))
        return 0
    others = ", ".join(f"{k} {v}" for k, v in totals.items() if k != "done")
    print(f"{spec.name}: {totals['done']}/{planned(spec, runs)} done ({others}) in {store.root}")
    for line in adaptive.lines(adaptive.summary(spec, store)) if adaptive.is_adaptive(spec) else []:
        print(line)
    for key, cells in matrix.items():
        print(f"  {key:<16} " + "  ".join(f"{v} {c['done']}/{c['total']}" for v, c in cells.items()))
    if partial:
        at = ", ".join(
            f"{n} at update {step:,} of {total:,}"
            for (step, total), n in sorted(Counter((s, length[k]) for k, s in partial.items()).items())
        )
        print(f"  checkpointed     {len(partial)} runs mid-way ({at}): `recipe sweep run` resumes them there")
    _say_stale(changed)
    _say_failures(failed_runs[:10], len(failed_runs))
    return 0


def cmd_sweep_plan(args: argparse.Namespace) -> int:
    """The study's runs, their state against the results store, and how they split per axis."""
    import collections
    import time

    from analysis import adaptive
    from analysis.study import load_study, study_states
    from jobs.driver import dataset_problems
    from sweeps.plan import axis_values, planned, stale_reasons

    start = time.perf_counter()
    spec, runs, store = load_study(args.spec, args.results, args.max_runs)
    _, totals, changed = study_states(spec, runs, store)
    counts = {key: dict(collections.Counter(values)) for key, values in axis_values(spec, runs).items()}
    stale = stale_reasons(changed)
    summary = {"name": spec.name, "total": planned(spec, runs), **totals, "stale_reasons": stale, "counts": counts}
    size = f"{planned(spec, runs)} runs"
    if adaptive.is_adaptive(spec):  # its size is a range; the counts are of the runs its store calls for so far
        summary["adaptive"] = adaptive.summary(spec, store)
        size = f"{summary['adaptive']['min_runs']}..{summary['adaptive']['max_runs']} runs, {planned(spec, runs)} so far"
    summary["plan_seconds"] = time.perf_counter() - start
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"{spec.name}: {size} ({', '.join(f'{k} {v}' for k, v in totals.items())}) in {store.root}")
        for key, values in summary["counts"].items():
            print(f"  {key:<16} " + "  ".join(f"{v}: {n}" for v, n in values.items()))
        _say_stale(changed)
    for problem in dataset_problems(runs) if not spec.search else []:
        print(f"note: {problem}", file=sys.stderr)  # a plan needs no data present; a run does
    return 0
