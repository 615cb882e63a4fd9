"""A study as it stands: its spec, its runs (for adaptive seeds, those its store's results call for
so far; for a search, the trials asked so far) and its results store, and each run's state there;
and `run_study`, which runs what it is missing. Here, above the store and the pool (jobs) and the
statistics (analysis.ranking) that an adaptive plan reads."""

from __future__ import annotations

import sys
import warnings
from dataclasses import dataclass

from sweeps.plan import dataset_changes, planned, run_states, state_counts


def load_study(spec_path: str, results: str | None = None, max_runs: int | None = None, keep_configs: bool = True):
    """The spec, its runs as a RunTable (for a search: those of the trials asked so far; for
    adaptive seeds: the seeds the store's results call for so far) and its results store
    (`results`, default results/<spec name>). A grid's plan comes from its cache where it can
    (sweeps.run_table): then the spec is a PlannedSpec, and the table expands its configs when asked."""
    from pathlib import Path

    from jobs.store import ResultsStore
    from sweeps import MAX_RUNS, SpecError
    from sweeps.run_table import RunTable, cache_key, read, write

    trusted = "recipe.config" not in sys.modules  # else this process may have changed what expands the spec
    key = cache_key(spec_path, trusted)
    bound = MAX_RUNS if max_runs is None else max_runs
    cached = read(key, spec_path, bound)
    if cached:
        spec, runs = cached
        unread = spec.unread
    else:
        from sweeps.expand import iter_runs, unread_keys
        from sweeps.plan import table_keys
        from sweeps.spec import load_spec

        spec = load_spec(spec_path, max_runs=bound)
        unread = {} if spec.search else unread_keys(spec)
    for field, who in unread.items():
        warnings.warn(
            f"{spec_path}: '{field}' is read by no run of this study (only {who} reads it): every run takes its default", stacklevel=2
        )
    if results and Path(results).exists() and not Path(results).is_dir():
        raise SpecError(f"--results {results}: is a file; give a results folder (default results/{spec.name})")
    store = ResultsStore(results or f"results/{spec.name}")
    if cached:
        return spec, runs, store
    if spec.search:
        from jobs.search import known_runs

        return spec, RunTable.of(known_runs(spec, store), table_keys(spec)), store
    if spec.adaptive:  # the seeds each configuration has, given what the store holds
        from analysis.adaptive import flat, study_configurations

        return spec, RunTable.of(flat(study_configurations(spec, store)), table_keys(spec)), store
    runs = RunTable.of(iter_runs(spec), table_keys(spec), keep=keep_configs, spec_path=spec_path)
    write(cache_key(spec_path, trusted), spec, runs, unread)  # now that every option it reads is registered
    return spec, runs, store


def study_states(spec, runs, store) -> tuple[dict[str, str], dict[str, int], dict[str, str]]:
    """run_id -> done | diverged | stale | failed | lost | missing, the counts, and run_id -> why a
    stale run's dataset changed: `plan`, `status` and `run` all count with this."""
    rows = store.statuses(extra=("dataset_version", "dataset_checksum"))
    stored = {run_id: entry["status"] for run_id, entry in rows.items()}
    changed = dataset_changes(runs, rows)
    states = run_states(runs, stored, changed)
    return states, state_counts(states, stored, planned(spec, runs)), changed


@dataclass(frozen=True)
class StudyOptions:
    """How a study runs: `recipe sweep run`'s flags, for a caller without a command line."""

    executor: str = "ray"  # or "serial"
    address: str | None = None  # an existing Ray cluster (default: RAY_ADDRESS, else an embedded local Ray)
    max_concurrent: int | None = None
    retry_failed: bool = False  # also rerun what failed or was lost
    rerun_stale: bool = False  # also train again what finished on a dataset that has since changed
    track: str = ""  # "", "tensorboard" or "wandb"
    progress: bool = True
    max_runs: int | None = None  # refuse a larger spec (None: load_spec's own bound)


def _stderr(line: str) -> None:
    print(line, file=sys.stderr)


def run_study(spec_path: str, results: str | None = None, options: StudyOptions = StudyOptions(), say=_stderr) -> dict:
    """Run what the study is missing (with `retry_failed`, also what failed or was lost; with
    `rerun_stale`, what finished on a dataset that has changed since, else refuse before running
    anything): a grid, a search, or adaptive seeds round by round. Returns the summary, whose `exit`
    is 0, 3 (failed or lost runs in the store), 2 (refused before training: `refused` says why in
    a line, `details` in more, if any),
    130 (interrupted: committed runs kept) or 1 (the disk filled up: the same). `say` gets the
    lines a person watching reads."""
    import errno
    import shlex
    import shutil
    import signal

    from sweeps.plan import failures

    spec, runs, store = load_study(spec_path, results, options.max_runs)
    states, before, changed = study_states(spec, runs, store)
    resume = ["recipe", "sweep", "run", spec_path, "--results", str(store.root)]  # the command that finishes the study
    resume += ["--executor", "serial"] if options.executor == "serial" else []
    summary = {"name": spec.name, "resume": shlex.join(resume)}
    if changed:
        refusal, details = _refuse_stale(spec, changed, options.rerun_stale, resume)
        if refusal:
            return {**summary, "exit": 2, "refused": refusal, "details": details}
    wanted = ("missing", "failed", "lost") if options.retry_failed else ("missing",)
    wanted += ("stale",) if options.rerun_stale else ()
    todo = [_tracked(r, store, options.track, spec.name) for r in runs.configs_of({r for r, s in states.items() if s in wanted})]
    spec = runs.sweep_spec(spec) if todo else spec  # a cached plan's spec: read in full where runs are to train
    kind = f"search of {spec.search.trials} trials per cell" if spec.search else f"{len(runs)} runs"
    kind += " so far (seeds {min}..{max} per configuration until resolved)".format(**vars(spec.seeds)) if spec.adaptive else ""
    retried = frozenset(r.run_id() for r in todo if states[r.run_id()] != "missing")
    note = f" (of them {len(retried)} failed, lost or stale, run again)" if retried else ""
    say(f"{spec.name}: {kind}, {before['done']} done, {len(todo)} to run{note} -> {store.root}")
    if refusal := _preflight(options, store, todo, say):  # before any tier is built or run trained
        return {**summary, "exit": 2, "refused": refusal}
    pool, refusal = _pool(options, spec, store, needed=bool(todo or (spec.search and before["missing"])))
    if refusal:
        return {**summary, "exit": 2, "refused": f"{spec_path}: {refusal}"}
    signal.signal(signal.SIGTERM, _terminate_as_interrupt)  # after Ray's start, which installs a handler of its own
    counts: dict = {}
    try:
        if pool is None:
            store.compact()  # nothing to run: still merge what an earlier, stopped driver left
        elif spec.search:
            from jobs.search import run_search

            counts = run_search(spec, pool, store, progress=options.progress, track=options.track)
        elif spec.adaptive:
            counts = _adaptive_rounds(spec_path, results, options, spec, store, pool, todo, retried, wanted)
        else:
            from jobs.driver import run_grid  # the trainer's imports: only where there is a run to train

            counts = run_grid(todo, pool, store, pack=spec.pack, progress=options.progress, retry=retried)
    except KeyboardInterrupt:
        say(f"\n{spec.name}: interrupted; committed runs are kept, `{summary['resume']}` resumes")
        return {**summary, "exit": 130}
    except OSError as exc:
        if exc.errno != errno.ENOSPC:
            raise
        free = shutil.disk_usage(store.root).free
        say(
            f"\n{spec.name}: no space left on the device of {store.root} ({free / 1e6:.1f} MB free; a run commits about "
            f"{store.bytes_per_run() / 1e3:.0f} KB); committed runs are kept: free some space, then `{summary['resume']}` resumes"
        )
        return {**summary, "exit": 1}
    if pool is None:  # nothing ran: the states are as they were (a compaction moves rows, it changes none)
        states, after = states, before
    else:
        runs = load_study(spec_path, results, options.max_runs)[1] if spec.search or spec.adaptive else runs
        states, after, _ = study_states(spec, runs, store)
    ran = sum(counts.get(k, 0) for k in ("ok", "diverged", "failed", "lost"))
    failed_runs = failures(store, states)
    return {**summary, "ran": ran, **counts, **after, "failures": failed_runs, "exit": 3 if failed_runs else 0}


def stale_lines(changed: dict[str, str]) -> list[str]:
    from sweeps.plan import stale_reasons

    return [f"  stale  {n} run{'s' * (n != 1)}: {why}" for why, n in stale_reasons(changed).items()]


def failure_lines(failures: list[dict], total: int) -> list[str]:
    out = [f"  {f['status']:<6} {f['run_id']}: {f['error']}" for f in failures]
    if total > len(failures):
        out.append(f"  ... and {total - len(failures)} more (recipe sweep status SPEC --json lists them)")
    return out


def _terminate_as_interrupt(signum, frame) -> None:
    raise KeyboardInterrupt  # SIGTERM (a scheduler's stop) takes Ctrl-C's path: in-flight runs dropped, the store compacted


def _tracked(cfg, store, track: str, project: str):
    """A sweep's live logs go under its store (`track` turns them on; `tracking` in a spec too), W&B's
    in the project of the study's name."""
    from recipe.tracking import FOLDERS, tracked

    return tracked(cfg, cfg.tracking_dir or store.root / FOLDERS.get(track or cfg.tracking, "tensorboard"), track, project)


def _adaptive_rounds(spec_path, results, options, spec, store, pool, todo, retried, wanted) -> dict:
    """Adaptive seeds: train `todo`, then what the store's results call for next, round by round (analysis.adaptive)."""
    from analysis.adaptive import run_rounds
    from jobs.driver import run_grid

    again = {"ids": retried}

    def next_round(tried: set[str]) -> list:
        runs = load_study(spec_path, results, options.max_runs)[1]
        states = study_states(spec, runs, store)[0]
        # a failed run is retried once per call (retry_failed): a run failing every time must not loop
        batch = [r for r in runs.configs if states[r.run_id()] == "missing" or (states[r.run_id()] in wanted and r.run_id() not in tried)]
        again["ids"] = frozenset(r.run_id() for r in batch if states[r.run_id()] != "missing")
        return [_tracked(r, store, options.track, spec.name) for r in batch]

    def train(batch: list) -> dict:
        return run_grid(batch, pool, store, pack=spec.pack, progress=options.progress, retry=again["ids"])

    return run_rounds(todo, train, next_round)


def _refuse_stale(spec, changed: dict[str, str], rerun_stale: bool, resume: list[str]) -> tuple[str, list[str]]:
    """Why stored runs on changed data stop the study before it trains anything ("" when they
    don't), and the lines that say which and how to go on."""
    import shlex

    if not rerun_stale:  # training on would mix two datasets' results under one name
        again = f"  nothing was run; `{shlex.join([*resume, '--rerun-stale'])}` trains them again on today's data"
        return f"{spec.name}: {len(changed)} stored runs trained on a dataset that has since changed:", [*stale_lines(changed), again]
    if spec.search:
        return f"{spec.name}: a search's trials were told their values on the old data; start it again in a new --results", []
    return "", []


def _pool(options: StudyOptions, spec, store, needed: bool) -> tuple:
    """The pool the runs go to (None where nothing is to run), or why none can hold a run."""
    if not needed:
        return None, ""
    from jobs.driver import make_pool
    from jobs.ray_executor import Infeasible

    try:
        return make_pool(options.executor, spec.resources, store, options.address, options.max_concurrent), ""
    except Infeasible as exc:  # Ray would queue the runs forever, saying nothing
        return None, str(exc)


def _refused_store(store, todo: list) -> str:
    """Why `store` cannot take this study ("" if it can): imported from marl-eval (its rows another
    trainer's), or it could not be compacted, or with runs `todo` committed (a store with nothing to
    run may be read-only). Checked before training any."""
    import tempfile

    if source := store.imported_from:
        return f"{store.root} is imported from the marl-eval file {source}; give it its own --results"
    lock = store.root / ".lock"
    if lock.is_dir():
        return f"{lock} is a directory where the store keeps its lock file; remove it"
    if not todo:
        return ""
    try:
        store.root.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=store.root, prefix=".probe-"):
            pass
    except OSError as exc:
        return f"cannot write the results folder {store.root} ({exc.strerror or exc})"
    return ""


def _preflight(options: StudyOptions, store, todo: list, say) -> str:
    """Why the study must not start ('' when it may: a store it must not write); then, once per
    dataset, what is missing here (its runs fail with it, stored, and `retry_failed` reruns them
    once it is there; the others run), and the built tiers it needs are built. On a cluster the
    workers' disks are their own: neither datasets nor tiers are looked at here."""
    import os

    if refusal := _refused_store(store, todo):
        return refusal
    if not todo or not (options.executor == "serial" or not (options.address or os.environ.get("RAY_ADDRESS"))):
        return ""
    from jobs.driver import build_tiers, dataset_problems
    from sweeps.run_table import RunTable

    for problem in dataset_problems(RunTable.of(todo, keep=False)):
        say(f"recipe sweep run: warning: {problem}: they will fail with it")
    build_tiers(todo)
    return ""
