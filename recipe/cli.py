"""`recipe`: the command line. Subcommands import what they need inside, so `recipe train`
starts fast and the trainer never depends on the sweep, job or analysis packages."""

from __future__ import annotations

import argparse
import json
import math
import sys
import warnings
from pathlib import Path


def _config_help() -> str:
    from recipe.config import RunConfig
    from recipe.options import AXES

    lines = ["config keys (key=value):"]
    for name, f in RunConfig.model_fields.items():
        doc = " ".join((f.description or "").split())
        registered = f" Registered: {', '.join(AXES[name].names())}." if name in AXES else ""
        lines.append(f"  {name} (default {f.default!r}): {doc}{registered}")
    return "\n".join([*lines, "", *_task_defaults_help()])


def _task_defaults_help() -> list[str]:
    """Each task's own defaults (over the global ones above; paper_scale=true drops its sizes)."""
    from recipe.config import SIZE_FIELDS
    from recipe.tasks import get_task, task_names

    lines = ["task defaults (over the defaults above; paper_scale=true keeps the paper's sizes, key=value wins over both):"]
    for name in task_names():
        defaults = get_task(name).defaults
        sizes = [f"{k}={defaults[k]}" for k in SIZE_FIELDS if k in defaults]
        others = [f"{k}={v}" for k, v in defaults.items() if k not in SIZE_FIELDS]
        lines.append(f"  {name}: {' '.join(sizes) or '(the global defaults)'}" + (f"; also {' '.join(others)}" if others else ""))
    return lines


class _TrainHelp(argparse.RawDescriptionHelpFormatter):
    """`recipe train --help`: the config keys' epilog is built only when the help is shown (it
    imports the config and the tasks, which the other commands need not)."""

    def add_text(self, text):
        super().add_text(_config_help() if text == _CONFIG_KEYS else text)


_CONFIG_KEYS = "{config keys}"


def _positive(text: str) -> int:
    """argparse type: an integer >= 1 (a bootstrap needs at least one resample)."""
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"give an integer >= 1 (got {text})")
    return value


def _jsonable(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if hasattr(value, "tolist"):
        return value.tolist()
    return value


def cmd_train(args: argparse.Namespace) -> int:
    from pydantic import ValidationError

    from recipe.config import RunConfig, config_error, parse_overrides, unread_fields
    from recipe.train import train

    try:
        overrides = parse_overrides(args.overrides)
        cfg = RunConfig(**overrides)
    except ValidationError as exc:
        print(f"recipe train: invalid config: {config_error(exc)}", file=sys.stderr)
        return 2
    except ValueError as exc:
        print(f"recipe train: invalid config: {exc}", file=sys.stderr)
        return 2
    for field, who in unread_fields(cfg, overrides).items():
        print(f"recipe train: warning: {field}={overrides[field]} is not read by this run (only {who} reads it)", file=sys.stderr)
    try:
        result = train(cfg, progress=not args.no_progress)
    except (ValueError, FileNotFoundError, ImportError) as exc:  # the dataset: missing, mismatched, unreadable
        print(f"recipe train: {exc}", file=sys.stderr)
        return 2
    from recipe.tasks import task_extras

    summary = {**result.summary(), "provenance": result.provenance}
    columns, text = task_extras(result)
    if text:
        print(text)
    summary.update(columns)
    if args.out:
        print(f"rows written to {result.to_parquet(args.out)}", file=sys.stderr)
    if args.json:
        print(json.dumps({k: _jsonable(v) for k, v in summary.items()}))
    else:
        print(
            f"run {summary['run_id']}: {summary['status']} after {summary['steps']} updates, "
            f"{summary['updates_per_second']:.1f} updates/s, final eval return {summary['eval_return_mean']}"
        )
        if result.error:
            print(result.error, file=sys.stderr)
    return 0 if result.status in ("ok", "diverged") else 1


def cmd_didactic(args: argparse.Namespace) -> int:
    from pydantic import ValidationError

    from recipe.config import config_error
    from recipe.didactic import run_didactic
    from recipe.envs.two_step import format_matrices

    try:  # any registered value learning the two-step game's runs accept
        out = run_didactic(seeds=args.seeds, value_learning=args.value_learning, progress=not args.no_progress)
    except ValidationError as exc:
        print(f"recipe didactic: {config_error(exc)}", file=sys.stderr)
        return 2
    summary = {}
    for decomposition, res in out.items():
        payoffs = res["payoffs"]
        print(f"\n{decomposition.upper()} ({args.value_learning}), Q_tot mean ± 2 std over {args.seeds} seeds:")
        print(format_matrices(res["q_mean"], res["q_two_std"]))
        print(f"  greedy joint payoff per seed: {payoffs}")
        summary[decomposition] = {"payoffs": payoffs, "q_mean": res["q_mean"].round(3).tolist()}
    print("\nThe paper: VDN settles on the safe state (7); Mix finds the coordinated 8.")
    if args.json:
        print(json.dumps(summary))
    return 0


def cmd_env_info(args: argparse.Namespace) -> int:
    import time

    from recipe.datatools.info import task_layouts
    from recipe.evaluate import random_episode_return
    from recipe.references import REFERENCES
    from recipe.tasks import get_task

    try:
        task = get_task(args.task, layout=args.layout)
        env = task.make_env()
    except (ValueError, ImportError) as exc:
        print(f"recipe env info: {exc}", file=sys.stderr)
        return 2
    spec = env.spec
    start = time.perf_counter()
    random_return = random_episode_return(env, seed=args.seed)
    env.close()
    reference = task.current.reference
    info = {
        "task": task.name,
        "layout": task.current.name,
        "agents": spec.n_agents,
        "obs_dims": list(spec.obs_dims),
        "obs_dim": spec.obs_dim,
        "state_dim": spec.state_dim,
        "action_dim": spec.action_dim,
        "discrete": spec.discrete,
        "episode_limit": spec.episode_limit,
        "random_return": random_return,
        "random_episode_seconds": time.perf_counter() - start,
        "datasets": list(task.datasets),
        "reference": REFERENCES[reference].__dict__ if reference in REFERENCES else None,
        "layouts": task_layouts(task),
    }
    if args.json:
        print(json.dumps(info))
    else:
        for key, value in info.items():
            if key != "layouts":
                print(f"{key:>22}: {value}")
        print(f"{'layouts':>22}: (layout=NAME; auto picks the dataset's own)")
        for lay in info["layouts"]:
            ref = lay["reference"]
            scored = f"scored {ref['min']} / {ref['max']}" if ref else "not scored against the paper"
            sizes = f"obs {lay['obs_dim']}, state {lay['state_dim']}, action {lay['action_dim']}"
            print(f"{'':>24}{lay['name']}: {sizes}; {scored}; {lay['about']}")
    return 0


def cmd_data_check(args: argparse.Namespace) -> int:
    from recipe.datatools.check import check_dataset
    from recipe.datatools.info import recorded_task

    task = recorded_task(args.dataset, args.task)
    if task is None:
        raise ValueError(f"--task: which task is {args.dataset} for? (e.g. --task 2ant)")
    task = task.resolve(args.layout or "auto", args.dataset)
    rows = check_dataset(task, task.read(args.dataset))
    failed = [r["check"] for r in rows if r["status"] == "FAIL"]
    if args.json:
        print(json.dumps({"task": task.name, "layout": task.current.name, "dataset": args.dataset, "ok": not failed, "checks": rows}))
    else:
        print(f"{args.dataset} against task '{task.name}' in layout '{task.current.name}':")
        width = max(len(r["check"]) for r in rows)
        for r in rows:
            print(f"  {r['status']:<5} {r['check']:<{width}}  {r['detail']}")
        print(f"{'FAILED: ' + ', '.join(failed) if failed else 'all checks passed'}")
    return 1 if failed else 0


def _data_list(args: argparse.Namespace) -> None:
    from recipe.data.build import dataset_path, qualities
    from recipe.data.download import DATASETS
    from recipe.data.store import is_dataset
    from recipe.tasks import _FACTORIES

    print("built by marl-recipe (recipe data build TASK QUALITY; * = in the cache):")
    for task in sorted(_FACTORIES):
        names = [q + ("*" if is_dataset(dataset_path(task, q)) else "") for q in qualities(task)]
        if names:
            print(f"  {task:<24} {' '.join(names)}")
    print("published OG-MARL datasets (recipe data download NAME):")
    for name, ds in sorted(DATASETS.items()):
        size = f"{ds.size_gb:.2f} GB" if ds.size_gb else ""
        print(f"  {name:<36} {size:>8}  {', '.join(ds.qualities)}")


def _data_build(args: argparse.Namespace) -> None:
    from recipe.data.build import build
    from recipe.datatools.info import dataset_info
    from recipe.machine import cores_given
    from recipe.tasks import get_task

    workers = args.workers or cores_given()
    path = build(args.task, args.quality, get_task(args.task).make_env, force=args.force, size=args.size, workers=workers)
    print(json.dumps(dataset_info(str(path))))


def _data_export(args: argparse.Namespace) -> None:
    from recipe.data.build import build
    from recipe.data.export import export_vault
    from recipe.data.store import is_dataset
    from recipe.tasks import get_task

    if args.quality is None:
        if not is_dataset(args.target):
            raise ValueError(f"{args.target} is not a dataset folder of ours (meta.json and .npy files); a built tier: TASK QUALITY")
        path = Path(args.target)
    else:
        path = build(args.target, args.quality, get_task(args.target).make_env, size=args.size)
    out = export_vault(path, args.vault)
    print(json.dumps({"vault": str(out), "from": str(path)}))


def _data_record(args: argparse.Namespace) -> None:
    from recipe.data.build import record
    from recipe.machine import cores_given
    from recipe.tasks import get_task

    spec = record(args.task, get_task(args.task).make_env, workers=cores_given())
    print(json.dumps({"checksums": spec["checksums"], "reference": spec.get("reference")}))


def _data_download(args: argparse.Namespace) -> int:
    from recipe.data.build import cache_dir
    from recipe.data.download import DownloadError, download

    try:
        cache = args.cache or cache_dir() / "og-marl"
        print(download(args.name, cache, base_url=args.base_url, sha256=args.sha256, keep_zip=args.keep_zip))
    except DownloadError as exc:  # checksum, unsafe archive, offline: say it, keep what was fetched
        print(f"recipe data download: {exc}", file=sys.stderr)
        return 2
    return 0


def _data_policies(args: argparse.Namespace) -> None:
    from pathlib import Path

    import numpy as np
    import pyarrow.parquet as pq

    from recipe.data.build import select_tiers, snapshot_returns, tier_files
    from recipe.evaluate import random_episode_return
    from recipe.tasks import get_task

    table = pq.read_table(args.runs)
    returns = {int(r["step"]): float(r["eval_return_mean"]) for r in table.to_pylist() if r.get("eval_return_mean") is not None}
    snapshots = {int(f.stem.split("_")[1]) for f in Path(args.snapshots).glob("actor_*.pt")}
    returns = {s: r for s, r in returns.items() if s in snapshots}  # evaluations of a saved snapshot only
    config = json.loads((table.schema.metadata or {}).get(b"recipe.config", b"{}"))
    keys = ("task", "mode", "decomposition", "value_learning", "extraction", "alpha", "normalization", "hidden_dim",
            "hidden_layers", "batch_sequences", "sequence_length", "lr", "discount", "learning_starts", "exploration_noise",
            "policy_every", "buffer_capacity", "seed")  # fmt: skip
    env = get_task(args.task).make_env()
    random_return = float(np.mean([random_episode_return(env, seed) for seed in range(10)]))
    if args.reevaluate:  # rank every snapshot by the return its tier would hold: N episodes at the tiers' noise
        returns = snapshot_returns(env, Path(args.snapshots), args.reevaluate, noise=0.05 if get_task(args.task).smac_tiers else 0.1)
    env.close()
    training = {k: config[k] for k in keys if k in config}
    spec = select_tiers(args.task, Path(args.snapshots), returns, random_return, get_task(args.task).smac_tiers, args.size, training)
    chosen = {k: tier_files(v) for k, v in spec["tiers"].items()}
    print(json.dumps(chosen | {"random_return": random_return}))


def _data_info(args: argparse.Namespace) -> None:
    from recipe.datatools.info import dataset_info

    info = dataset_info(args.target, args.task, args.layout, args.size)
    print(json.dumps(info) if args.json else "\n".join(f"{k:>20}: {v}" for k, v in info.items()))


def _data_stats(args: argparse.Namespace) -> None:
    from pathlib import Path

    from recipe.data.coverage import coverage, describe
    from recipe.datatools.info import open_any
    from recipe.datatools.tools import stats, stats_figure

    steps, meta = open_any(args.target, args.task, args.layout)
    summary = {"dataset": args.target, **stats(steps, meta.get("discrete", meta.get("environment", {}).get("discrete")))}
    reference = open_any(args.cells_from, args.task, args.layout)[0] if args.cells_from else None
    summary["coverage"] = coverage(steps, summary["discrete"], reference, args.cells_from or "this dataset", args.seed)
    if args.figure:
        from recipe.io import atomic_write

        fig = stats_figure(steps, summary, title=args.target)
        atomic_write(args.figure, lambda tmp: fig.savefig(tmp, dpi=110, format=Path(args.figure).suffix.lstrip(".") or "png"))
        summary["figure"] = args.figure
    if args.json:
        print(json.dumps(summary))
        return
    for key in ("episode_return", "episode_length"):
        d = summary[key]
        quartiles = f"min {d['min']:.4g}, q25 {d['q25']:.4g}, median {d['median']:.4g}, q75 {d['q75']:.4g}, max {d['max']:.4g}"
        print(f"{key:>16}: {d['count']} episodes, mean {d['mean']:.4g} ± {d['std']:.4g}; {quartiles}" if d["count"] else f"{key:>16}: none")
    print(f"{'transitions':>16}: {summary['transitions']} ({summary['unfinished_transitions']} in an unfinished episode)")
    for i, agent in enumerate(summary["actions_per_agent"]):
        print(f"{f'agent {i}':>16}: " + ", ".join(f"{k} {v}" if isinstance(v, list) else f"{k} {v:.3g}" for k, v in agent.items()))
    print(f"{'coverage':>16}: {describe(summary['coverage'])}")
    if args.figure:
        print(f"{'figure':>16}: {args.figure}")


def _data_subsample(args: argparse.Namespace) -> None:
    from recipe.datatools.info import open_any
    from recipe.datatools.tools import episodes, read_histogram, return_bins, subsample, write

    histogram = read_histogram(args.histogram) if args.histogram else None  # a bad file fails before the dataset is read
    steps, meta = open_any(args.target, args.task, args.layout)
    like = None
    if args.like:
        like_steps, _ = open_any(args.like, args.task, args.layout)
        like = episodes(like_steps)[2]
    out = subsample(steps, args.transitions, args.episodes, args.by_return, like, args.seed, histogram)
    details = {k: getattr(args, k) for k in ("transitions", "episodes", "by_return", "like", "seed")}
    if histogram is not None:  # the target as read, and the kept episodes' counts in its bins
        kept = return_bins(episodes(out)[2], histogram["edges"])
        details["histogram"] = {**histogram, "kept": [int((kept == b).sum()) for b in range(len(histogram["weights"]))]}
    written = write(args.out, out, "subsample", [(args.target, steps, meta)], **details)
    print(json.dumps({"path": args.out, **{k: written[k] for k in ("transitions", "episodes", "episode_return_mean", "checksum")}}))


def _data_combine(args: argparse.Namespace) -> None:
    from recipe.datatools.info import open_any
    from recipe.datatools.tools import combine, write

    opened = [(name, *open_any(name, args.task, args.layout)) for name in args.targets]
    steps, dropped = combine([s for _, s, _ in opened])
    written = write(args.out, steps, "combine", opened, unfinished_transitions_left_out=dropped)
    print(json.dumps({"path": args.out, **{k: written[k] for k in ("transitions", "episodes", "episode_return_mean", "checksum")}}))


DATA_COMMANDS = {
    "stats": _data_stats,
    "subsample": _data_subsample,
    "combine": _data_combine,
    "list": _data_list,
    "build": _data_build,
    "record": _data_record,
    "export": _data_export,
    "download": _data_download,
    "policies": _data_policies,
    "info": _data_info,
    "check": cmd_data_check,
}


def cmd_data(args: argparse.Namespace) -> int:
    try:
        return DATA_COMMANDS[args.data_command](args) or 0
    except (ValueError, FileNotFoundError, ImportError, OSError) as exc:
        print(f"recipe data {args.data_command}: {exc}", file=sys.stderr)
        return 2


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


def cmd_report(args: argparse.Namespace) -> int:
    """Every figure whose data the results store has, with tables, completion and provenance, in OUT/index.html."""
    from pathlib import Path

    from analysis.marl_eval import imported_source
    from analysis.report import render_report
    from sweeps.spec import SpecError

    for results in args.results:
        if not (Path(results) / "runs").is_dir():
            print(f"recipe report: {results} is not a results store (it has no runs/ folder)", file=sys.stderr)
            return 2
        if source := imported_source(results):  # no design cells to draw: it goes beside ours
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
    from pathlib import Path

    from analysis.claims import committed_stores, evaluate, load_study, readme_block, seeds, write_readme
    from sweeps.spec import SpecError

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
    from pathlib import Path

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
    from recipe.bench import cli

    return cli(args)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="recipe", description="Offline multi-agent RL: the paper's design space as one trainer.")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("train", help="one run from key=value settings", epilog=_CONFIG_KEYS, formatter_class=_TrainHelp)
    p.add_argument("overrides", nargs="*", metavar="key=value")
    p.add_argument("--json", action="store_true", help="last line of stdout: the run's summary as JSON")
    p.add_argument("--out", metavar="FILE.parquet", help="write the run's metric rows to Parquet")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_train)

    p = sub.add_parser("didactic", help="the two-step game study: VDN vs Mix over seeds, Q_tot matrices")
    p.add_argument("--seeds", type=_positive, default=5)
    p.add_argument("--value-learning", default="td", help="a registered value learning (recipe train --help lists them)")
    p.add_argument("--json", action="store_true")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=cmd_didactic)

    p = sub.add_parser("env", help="environments: `recipe env info TASK`")
    env_sub = p.add_subparsers(dest="env_command", required=True)
    p = env_sub.add_parser("info", help="agents, observation/state/action sizes, episode limit, one random episode's return, layouts")
    p.add_argument("task")
    p.add_argument("--layout", default="", help="one of the task's layouts (default: its first)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_env_info)

    p = sub.add_parser("data", help="datasets: list, build, download, info, check")
    data_sub = p.add_subparsers(dest="data_command", required=True)
    data_sub.add_parser("list", help="built tiers per task and the published OG-MARL datasets")
    p = data_sub.add_parser("build", help="build TASK QUALITY from its committed behaviour policies into the cache")
    p.add_argument("task")
    p.add_argument("quality")
    p.add_argument("--force", action="store_true", help="rebuild even if cached")
    p.add_argument("--size", type=int, default=0, help="transitions (0: the tier's full size; N: the first whole episodes reaching N)")
    p.add_argument("--workers", type=_positive, default=None, help="processes rolling episodes out (default: every core; same data)")
    p = data_sub.add_parser("export", help="a built tier (TASK QUALITY) or dataset folder (PATH) as OG-MARL vault DIR/<task>.vlt/<Quality>")
    p.add_argument("target", help="TASK (with QUALITY) or a dataset folder")
    p.add_argument("quality", nargs="?", help="the tier, e.g. medium (built into the cache first if need be)")
    p.add_argument("--vault", required=True, help="the folder the <scenario>.vlt folder goes into")
    p.add_argument("--size", type=int, default=0, help="a tier's first whole episodes reaching N transitions (0: full size)")
    p = data_sub.add_parser("record", help="maintainers: build every tier of TASK at full size, record checksums and reference")
    p.add_argument("task")
    p = data_sub.add_parser("download", help="download a published OG-MARL dataset, e.g. omiga/mamujoco/2ant")
    p.add_argument("name")
    p.add_argument("--cache", help="cache folder (default: $RECIPE_DATA_DIR/og-marl)")
    p.add_argument("--base-url", help="a mirror of OG-MARL's Hugging Face dataset (default: $RECIPE_OGMARL_BASE_URL, else theirs)")
    p.add_argument("--sha256", help="the zip's expected sha256")
    p.add_argument("--keep-zip", action="store_true", help="keep the verified zip after unpacking")
    p = data_sub.add_parser("policies", help="maintainers: pick tier policies from an online run's snapshots (policy_dir) and rows")
    p.add_argument("task")
    p.add_argument("--snapshots", required=True, help="the run's policy_dir")
    p.add_argument("--runs", required=True, help="the run's --out Parquet (its evaluation rows rank the snapshots)")
    p.add_argument("--size", type=int, required=True, help="transitions per expert / medium tier (SMAC-style maps: episodes per tier)")
    p.add_argument("--reevaluate", type=int, default=0, metavar="N", help="rank every snapshot by N episodes at the tiers' noise")
    p = data_sub.add_parser("info", help="statistics of TASK/QUALITY, a dataset folder or a vault folder .../<scenario>.vlt/<quality>")
    p.add_argument("target", metavar="PATH_OR_NAME")
    p.add_argument("--task", help="the task a vault is for (default: its metadata's, or its scenario's name)")
    p.add_argument("--layout", help="read it in this layout (default: the one it was recorded in)")
    p.add_argument("--size", type=int, default=0, help="TASK/QUALITY: the build of this many transitions (see data build)")
    p.add_argument("--json", action="store_true")
    p = data_sub.add_parser("stats", help="episode returns and lengths (mean, std, quartiles), per-agent actions; --figure")
    p.add_argument("target", metavar="DATASET", help="TASK/QUALITY, a published name, a dataset folder or a vault quality folder")
    p.add_argument("--task", help="the task a vault is read for (its layout's rules; default: its metadata's or scenario's)")
    p.add_argument("--layout", help="read it in this layout (default: the one it was recorded in)")
    p.add_argument("--figure", help="write histograms of returns and lengths and the per-agent actions here (.png, .pdf)")
    p.add_argument("--cells-from", metavar="OTHER", help="coverage: fit the grid on OTHER's steps (one grid for datasets of a task)")
    p.add_argument("--seed", type=int, default=0, help="coverage: the seed of the sampled transitions")
    p.add_argument("--json", action="store_true")
    p = data_sub.add_parser("subsample", help="whole episodes up to N transitions or N episodes, by return; our format")
    p.add_argument("target", metavar="DATASET")
    p.add_argument("--out", required=True, help="the new dataset's folder")
    size = p.add_mutually_exclusive_group(required=True)
    size.add_argument("--transitions", type=int, help="whole episodes until they hold N transitions")
    size.add_argument("--episodes", type=int, help="N episodes")
    p.add_argument("--by-return", default="random", choices=["random", "top", "bottom", "like", "target"],
                   help="random episodes (seeded), the highest or lowest returns first, like --like's return histogram, "
                        "or the --histogram FILE target")  # fmt: skip
    p.add_argument("--like", metavar="DATASET", help="with --by-return like: match this dataset's returns (OG-MARL's subsample_similar)")
    p.add_argument("--histogram", metavar="FILE.json",
                   help='with --by-return target: {"edges": [e0, ..., eK], "weights": [w1, ..., wK]} (as subsample_bespoke)')  # fmt: skip
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--task")
    p.add_argument("--layout")
    p = data_sub.add_parser("combine", help="the finished episodes of several datasets, one after another; our format")
    p.add_argument("targets", nargs="+", metavar="DATASET")
    p.add_argument("--out", required=True, help="the new dataset's folder")
    p.add_argument("--task")
    p.add_argument("--layout")
    p = data_sub.add_parser("check", help="does DATASET agree with TASK's environment? sizes, signature, resets, rewards; exit 1 if not")
    p.add_argument("dataset", metavar="DATASET", help="TASK/QUALITY, a published name, a dataset folder or a vault quality folder")
    p.add_argument("--task", help="the task (default: a vault's metadata's, or its scenario's name)")
    p.add_argument("--layout", help="check against this layout (default: the one it was recorded in)")
    p.add_argument("--json", action="store_true", help="last line of stdout: the table as one JSON object")
    for p in data_sub.choices.values():
        p.set_defaults(func=cmd_data)

    p = sub.add_parser("sweep", help="studies from a YAML spec")
    sweep_sub = p.add_subparsers(dest="sweep_command", required=True)
    p = sweep_sub.add_parser("plan", help="the runs of a spec, their state in the results store and counts per axis; runs nothing")
    p.add_argument("spec")
    p.add_argument("--results", type=_results_folder, help="results folder (default results/<spec name>)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_sweep_plan)
    p = sweep_sub.add_parser("status", help="completion matrix per factor")
    p.add_argument("spec")
    p.add_argument("--results", type=_results_folder, help="results folder (default results/<spec name>)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_sweep_status)
    p = sweep_sub.add_parser("run", help="run what is missing: on Ray (embedded, or --address / RAY_ADDRESS), or serially")
    p.add_argument("spec")
    p.add_argument("--results", type=_results_folder, help="results folder (default results/<spec name>)")
    p.add_argument("--executor", choices=["ray", "serial"], default="ray")
    p.add_argument("--address", help="an existing Ray cluster (default: RAY_ADDRESS, else an embedded local Ray)")
    p.add_argument("--max-concurrent", type=_positive, help="runs in flight at once (default: as many as the CPUs allow)")
    p.add_argument("--retry-failed", action="store_true", help="also rerun the runs that failed or were lost (after fixing the cause)")
    p.add_argument("--rerun-stale", action="store_true", help="also train again the runs whose dataset has changed since")
    p.add_argument(
        "--track", nargs="?", const="tensorboard", default="", choices=("tensorboard", "wandb"),
        help="live curves of every run: TensorBoard in RESULTS/tensorboard (the default) or W&B (offline unless set up) in RESULTS/wandb",
    )  # fmt: skip
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=cmd_sweep_run)
    for name in ("plan", "status", "run"):  # a grid larger than this is refused before it is expanded
        sweep_sub.choices[name].add_argument("--max-runs", type=int, default=1_000_000, help="refuse a larger spec (default 1,000,000)")
    p = sweep_sub.add_parser("compact", help="merge a results store's small files (sweep run does it as it goes)")
    p.add_argument("results", metavar="RESULTS_DIR")
    p.add_argument("--all", action="store_true", help="also merge the compacted parts into one file per table")
    p.set_defaults(func=cmd_sweep_compact)

    p = sub.add_parser("report", help="render a results store's figures, tables, completion and provenance into an HTML page")
    p.add_argument("results", metavar="RESULTS_DIR", nargs="+", help="one results store, or several rendered as one report")
    p.add_argument("--out", metavar="DIR", help="output folder (default RESULTS_DIR/report)")
    p.add_argument(
        "--spec", action="append", help="the study's spec, for missing runs (default sweeps/<RESULTS_DIR name>.yaml); once per store"
    )
    p.add_argument("--baseline", metavar="FILE.json", help="published marl-eval results to draw beside ours where tasks match")
    p.add_argument(
        "--baseline-metric",
        metavar="NAME",
        help="the baseline's return metric (default: the first of episode_return, mean_episode_return, return it has)",
    )
    p.add_argument("--resamples", type=_positive, default=2000, help="bootstrap resamples of the seeds behind each rank probability")
    p.set_defaults(func=cmd_report)

    p = sub.add_parser("claims", help="the paper's claims measured on results stores: statistic, 95% interval over the seeds, verdict")
    p.add_argument("results", metavar="STORE", nargs="*", help="one results store or several (with --readme: default every committed one)")
    p.add_argument("--spec", action="append", help="only the runs of this study spec (once per store)")
    p.add_argument("--selection", choices=["in_sample", "crossfit"], default="in_sample", help="the paper's, or no peeking")
    p.add_argument("--resamples", type=_positive, default=2000, help="bootstrap resamples of the seeds (default 2000)")
    p.add_argument("--seed", type=int, default=0, help="the resampling's seed (default 0)")
    p.add_argument("--json", action="store_true", help='last line of stdout: {"claims": [...]}')
    p.add_argument("--readme", metavar="FILE", help="write the findings table (both selections) into FILE's generated block instead")
    p.set_defaults(func=cmd_claims)

    p = sub.add_parser("export", help="write a results store in another tool's format")
    p.add_argument("format", choices=["marl-eval"])
    p.add_argument("results", metavar="RESULTS_DIR")
    p.add_argument("--out", required=True, metavar="FILE.json", help="the marl-eval JSON (its settings beside it: FILE.algorithms.json)")
    p.set_defaults(func=cmd_export)

    p = sub.add_parser("import", help="another tool's results file as a results store, read with pandas as ours are")
    p.add_argument("format", choices=["marl-eval"])
    p.add_argument("file", metavar="FILE.json", help="a marl-eval JSON file (OG-MARL, Mava, BenchMARL or our export)")
    p.add_argument("--as", dest="store", required=True, metavar="STORE", help="the store's folder (an earlier import there is replaced)")
    p.add_argument(
        "--metric", metavar="NAME", help="the return metric (default: the first of episode_return, mean_episode_return, return it has)"
    )
    p.set_defaults(func=cmd_import)

    p = sub.add_parser("bench", help="speed: updates/s and GFLOP/s beside the machine's sgemm rate, packed runs, sampling")
    p.add_argument("--quick", action="store_true", help="headline configurations only, shorter windows (a few minutes)")
    p.add_argument("--json", action="store_true", help="last line of stdout: every figure as one JSON object")
    p.add_argument("--threads", type=int, default=0, help="torch threads (default: torch's own choice)")
    p.add_argument("--device", default="auto", choices=["auto", "cpu", "cuda"])
    p.add_argument("--pack", type=int, default=16, help="members K of the packed measurement")
    p.add_argument(
        "--study", action="store_true", help="the study-size regime (2 x 64, 8 x 10, one thread): solo, compiled, packed, packed + compiled"
    )
    p.set_defaults(func=cmd_bench)

    args = parser.parse_args(argv)
    shown = warnings.formatwarning
    warnings.formatwarning = _one_line  # a user reads the message, not our source line
    try:
        if args.command != "sweep":
            return args.func(args)
        from sweeps.spec import SpecError  # only the sweep commands read specs: `recipe train` stays light

        try:
            return args.func(args)
        except SpecError as exc:  # a malformed study spec: the message names the file and the key
            print(f"recipe sweep {args.sweep_command}: {exc}", file=sys.stderr)
            return 2
    except KeyboardInterrupt:  # Ctrl-C: one line, not a traceback (a sweep says how to resume itself)
        print(f"\nrecipe {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `recipe sweep status SPEC | head`: the reader stopped reading, no fault of ours
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # the interpreter's last flush must not raise again
        return 141
    finally:
        warnings.formatwarning = shown


def _one_line(message, category, filename, lineno, line=None) -> str:
    return f"warning: {message}\n"


if __name__ == "__main__":
    sys.exit(main())
