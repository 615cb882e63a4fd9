"""`recipe report / claims / export / import / bench`: reading results, the paper's claims, interchange, speed."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from recipe.cli.common import _jsonable


def cmd_report(args: argparse.Namespace) -> int:
    """Every figure whose data the results store has, with tables, completion and provenance, in OUT/index.html."""

    from analysis.report import render_report
    from jobs.store import ResultsStore
    from sweeps import SpecError

    for results in args.results:
        if not (Path(results) / "runs").is_dir():
            print(f"recipe report: {results} is not a results store (it has no runs/ folder)", file=sys.stderr)
            return 2
        if source := ResultsStore(results).imported_from:  # no design cells to draw: it goes beside ours
            hint = f"draw it beside a store of ours with `recipe report RESULTS_DIR --baseline {source}`, or read it with analysis.load"
            print(f"recipe report: {results} is imported from the marl-eval file {source}; {hint}", file=sys.stderr)
            return 2
    if len(args.results) > 1 and not args.out:
        print("recipe report: several results stores need --out", file=sys.stderr)
        return 2
    try:
        summary = render_report(
            args.results,
            args.out or Path(args.results[0]) / "report",
            spec=args.spec,
            baseline=args.baseline,
            baseline_metric=args.baseline_metric,
            resamples=args.resamples,
        )
    except (SpecError, FileNotFoundError, ValueError) as exc:
        print(f"recipe report: {exc}", file=sys.stderr)
        return 2
    print(f"{len(summary['rendered'])} figures -> {summary['index']} (skipped: {', '.join(summary['skipped']) or 'none'})", file=sys.stderr)
    if "baseline" in summary["why_skipped"]:  # asked for by name: say why it is not drawn
        print(f"recipe report: baseline skipped: {summary['why_skipped']['baseline']}", file=sys.stderr)
    print(json.dumps(summary))
    return 0


def cmd_claims(args: argparse.Namespace) -> int:
    """Each claim of the paper measured on results stores: statistic, 95% interval, verdict (analysis/claims)."""

    from analysis.claims import committed_stores, evaluate, load_study, readme_block, seeds, write_readme
    from sweeps import SpecError

    if not args.results and not args.readme:
        print("recipe claims: give a results store (or --readme FILE, which reads every committed store under results/)", file=sys.stderr)
        return 2
    for store in args.results:
        if not (Path(store) / "runs").is_dir():
            print(f"recipe claims: {store} is not a results store (it has no runs/ folder)", file=sys.stderr)
            return 2
    if args.spec and len(args.spec) != len(args.results):
        print(
            f"recipe claims: give one --spec per results store ({len(args.results)} stores, {len(args.spec)} specs) or none",
            file=sys.stderr,
        )
        return 2
    if args.readme:
        try:
            changed = write_readme(args.readme, readme_block(args.results or committed_stores(), args.resamples, args.seed))
        except ValueError as exc:
            print(f"recipe claims: {exc}", file=sys.stderr)
            return 2
        print(f"recipe claims: {args.readme} {'updated' if changed else 'already up to date'}", file=sys.stderr)
        return 0
    rows = []
    for store, spec in zip(args.results, args.spec or [None] * len(args.results), strict=True):
        try:
            study = load_study(store, spec, args.selection, args.resamples, args.seed)
        except (SpecError, FileNotFoundError, ValueError) as exc:
            print(f"recipe claims: {exc}", file=sys.stderr)
            return 2
        if args.selection == "crossfit" and len(study.runs) and seeds(study.runs)[0] < 2:
            print(
                f"recipe claims: --selection crossfit: {store} has a cell with one seed; crossfit scores each seed at the others' choice",
                file=sys.stderr,
            )
            return 2
        rows += evaluate(study)
    for row in rows:
        shown = "n/a" if row["value"] is None else f"{row['value']:.3g} [{row['low']:.3g}, {row['high']:.3g}]"
        print(f"{row['store']:<24} {row['claim']:<22} {row['verdict']:<25} {shown:<28} {row['detail']}")
    if args.json:
        keys = ("claim", "statistic", "value", "low", "high", "paper", "verdict", "scale", "seeds", "resolved")
        extra = ("parts", "null", "detail", "selection", "store")
        print(json.dumps({"claims": [{k: _jsonable(row[k]) for k in (*keys, *extra)} for row in rows]}))
    return 0


def cmd_export(args: argparse.Namespace) -> int:

    from analysis.marl_eval import export
    from analysis.results import load

    if not (Path(args.results) / "runs").is_dir():
        print(f"recipe export: {args.results} is not a results store (it has no runs/ folder)", file=sys.stderr)
        return 2
    try:
        print(json.dumps(export(load(args.results), args.out)))
    except ValueError as exc:
        print(f"recipe export: {exc}", file=sys.stderr)
        return 2
    return 0


def cmd_import(args: argparse.Namespace) -> int:
    """A published marl-eval file as a results store (analysis/marl_eval.py: how its names map to our columns)."""
    from analysis.marl_eval import import_store

    try:
        summary = import_store(args.file, args.store, metric=args.metric)
    except (ValueError, OSError) as exc:
        print(str(exc) if str(exc).startswith("recipe import") else f"recipe import: {exc}", file=sys.stderr)
        return 2
    done = f"{summary['runs']} runs of {', '.join(summary['algorithms'])} on {', '.join(summary['tasks'])}"
    print(f"{done} ({summary['metric']}) -> {summary['store']}", file=sys.stderr)
    print(json.dumps(summary))
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    """`recipe bench`: the paper's size (recipe/bench.py), or with --study the study's (recipe/bench_study.py)."""
    import os

    import torch

    from recipe.bench import jsonable, log, run  # rounded to 4 digits, unlike the other commands' JSON
    from recipe.bench_study import study

    if args.threads:
        torch.set_num_threads(args.threads)
    load = os.getloadavg()[0]
    if load > 0.5:  # today a busy minute before the run cut its CPU figures by 30%
        log(f"note: load average {load:.2f} before the run; CPU figures from a busy machine read low")
    if args.study:
        out = study(args.device)
        headline = {k: v for k, v in out.items() if k.startswith(("study_", "eval_speedup", "cpu"))}
        if args.json:
            print(json.dumps(jsonable({k: v for k, v in out.items() if k not in headline})))
            print(json.dumps(jsonable(headline)))
        else:
            for key, value in jsonable(out).items():
                print(f"{key:40s} {value}")
        return 0
    out = run(args.quick, args.device, k=args.pack)
    summary = {k: v for k, v in out.items() if k not in ("results", "sampling")}
    if args.json:
        print(json.dumps(jsonable(out)))
    else:
        for key, value in jsonable(summary).items():
            print(f"{key:32s} {value}")
    return 0
