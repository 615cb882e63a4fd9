"""`recipe train`, `recipe didactic`, `recipe env info`: one run, the didactic study, a task's environment."""

from __future__ import annotations

import argparse
import json
import sys

from recipe.cli.common import _jsonable, config_error, parse_overrides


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


def cmd_train(args: argparse.Namespace) -> int:
    from pydantic import ValidationError

    from recipe.config import RunConfig, unread_fields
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
