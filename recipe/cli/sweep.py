"""`recipe sweep run / status / plan / compact`: a study from its YAML spec, resumed where it stopped."""

from __future__ import annotations

import argparse
import json
import sys


def _say(lines: list[str]) -> None:
    for line in lines:
        print(line, file=sys.stderr)


def _results_folder(text: str) -> str:
    """argparse type of --results: a folder name, not an empty string (leave it out for results/<spec name>)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("empty; give a folder, or leave --results out for results/<spec name>")
    return text


def cmd_sweep_run(args: argparse.Namespace) -> int:
    """`analysis.study.run_study` with the command's flags: its summary printed (JSON on stdout), its exit code."""
    from analysis.study import StudyOptions, failure_lines, run_study

    options = StudyOptions(
        executor=args.executor, address=args.address, max_concurrent=args.max_concurrent, retry_failed=args.retry_failed,
        rerun_stale=args.rerun_stale, track=args.track, progress=not args.no_progress, max_runs=args.max_runs,
    )  # fmt: skip
    summary = run_study(args.spec, args.results, options)
    if "refused" in summary:
        _say([f"recipe sweep run: {summary['refused']}", *summary.get("details", [])])
    if "ran" not in summary:
        return summary["exit"]
    counts = {k: summary.get(k, 0) for k in ("ok", "diverged", "failed", "lost")}
    print(
        f"{summary['name']}: ran {summary['ran']} ({counts['ok']} ok, {counts['diverged']} diverged, {counts['failed']} failed, "
        f"{counts['lost']} lost) in {summary.get('seconds', 0)} s; store: {summary['done']} done, {summary['diverged']} diverged, "
        f"{summary['failed']} failed, {summary['lost']} lost, {summary['missing']} missing",
        file=sys.stderr,
    )
    _say(failure_lines(summary["failures"], summary["failed"] + summary["lost"]))
    if summary["failures"]:
        print(f"  fix the cause, then `{summary['resume']} --retry-failed`", file=sys.stderr)
    print(json.dumps({k: v for k, v in summary.items() if k not in ("exit", "resume")}))
    return summary["exit"]


def cmd_sweep_compact(args: argparse.Namespace) -> int:
    from jobs.claims import Claims
    from jobs.store import ResultsStore

    store = ResultsStore(args.results)
    if not store.runs_dir.is_dir():
        print(f"recipe sweep compact: {args.results}: no results store (no runs/ folder)", file=sys.stderr)
        return 2
    merged = store.compact(min_files=1, merge_parts=args.all)
    Claims(store.root).fold()  # an older store's per-run done claims: one file, not one per run
    print(json.dumps({"results": str(store.root), "merged_files": merged, "files": {k: len(store.files(store.root / k)) for k in merged}}))
    return 0


def cmd_sweep_status(args: argparse.Namespace) -> int:
    """Completion per factor: for every value of every axis, how many of its runs are done."""
    from collections import Counter

    from analysis.study import failure_lines, load_study, stale_lines, study_states
    from sweeps.plan import axis_counts, failures, planned, stale_reasons

    spec, runs, store = load_study(args.spec, args.results, args.max_runs, keep_configs=False)
    states, totals, changed = study_states(spec, runs, store)
    # mid-way runs of this spec (a finished run's checkpoint is gone: the rows hold it); torch reads
    # checkpoints, so a study with none is told its status without it
    partial = {}
    if any((store.root / ".checkpoints").glob("*")):
        from recipe.checkpoints import checkpointed_runs

        partial = {
            k: v for k, v in checkpointed_runs(store.root / ".checkpoints").items() if states.get(k) not in (None, "done", "diverged")
        }
    length = dict(zip(runs.ids, runs.column("num_updates"), strict=True)) if partial else {}
    matrix = axis_counts(runs, states)
    failed_runs = failures(store, states, most=10**9)
    if args.json:
        summary = {
            "name": spec.name,
            "total": planned(spec, runs),
            **totals,
            "stale_reasons": stale_reasons(changed),
            "checkpointed": partial,
        }
        if spec.adaptive:
            from analysis import adaptive

            summary["adaptive"] = adaptive.summary(spec, store)
        print(json.dumps({**summary, "matrix": matrix, "failures": failed_runs}))
        return 0
    others = ", ".join(f"{k} {v}" for k, v in totals.items() if k != "done")
    print(f"{spec.name}: {totals['done']}/{planned(spec, runs)} done ({others}) in {store.root}")
    if spec.adaptive:
        from analysis import adaptive

        for line in adaptive.lines(adaptive.summary(spec, store)):
            print(line)
    for key, cells in matrix.items():
        print(f"  {key:<16} " + "  ".join(f"{v} {c['done']}/{c['total']}" for v, c in cells.items()))
    if partial:
        at = ", ".join(
            f"{n} at update {step:,} of {total:,}"
            for (step, total), n in sorted(Counter((s, length[k]) for k, s in partial.items()).items())
        )
        print(f"  checkpointed     {len(partial)} runs mid-way ({at}): `recipe sweep run` resumes them there")
    _say(stale_lines(changed))
    _say(failure_lines(failed_runs[:10], len(failed_runs)))
    return 0


def cmd_sweep_plan(args: argparse.Namespace) -> int:
    """The study's runs, their state against the results store, and how they split per axis."""
    import time

    from analysis.study import load_study, stale_lines, study_states
    from jobs.driver import dataset_problems
    from sweeps.plan import axis_counts, planned, stale_reasons

    start = time.perf_counter()
    spec, runs, store = load_study(args.spec, args.results, args.max_runs, keep_configs=False)
    _, totals, changed = study_states(spec, runs, store)
    counts = axis_counts(runs)
    stale = stale_reasons(changed)
    summary = {"name": spec.name, "total": planned(spec, runs), **totals, "stale_reasons": stale, "counts": counts}
    size = f"{planned(spec, runs)} runs"
    if spec.adaptive:  # its size is a range; the counts are of the runs its store calls for so far
        from analysis import adaptive

        summary["adaptive"] = adaptive.summary(spec, store)
        size = f"{summary['adaptive']['min_runs']}..{summary['adaptive']['max_runs']} runs, {planned(spec, runs)} so far"
    summary["plan_seconds"] = time.perf_counter() - start
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"{spec.name}: {size} ({', '.join(f'{k} {v}' for k, v in totals.items())}) in {store.root}")
        for key, values in summary["counts"].items():
            print(f"  {key:<16} " + "  ".join(f"{v}: {n}" for v, n in values.items()))
        _say(stale_lines(changed))
    for problem in dataset_problems(runs) if not spec.search else []:
        print(f"note: {problem}", file=sys.stderr)  # a plan needs no data present; a run does
    return 0
