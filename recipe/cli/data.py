"""`recipe data ...`: list, build, export, record, download, policies, info, stats, subsample, combine, check."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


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
    from recipe.data.download import DATASETS
    from recipe.data.meta import dataset_path, is_dataset, qualities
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
    from recipe.data.meta import is_dataset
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
    from recipe.data.download import DownloadError, download
    from recipe.data.meta import cache_dir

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

    from recipe.data.build import tier_files
    from recipe.data.select import select_tiers, snapshot_returns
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
