"""`recipe`: the command line, one module per group of subcommands (run, data, sweep, report);
this one builds the parser and dispatches. Subcommands import what they need inside, so `recipe
train` starts fast and the trainer never depends on the sweep, job or analysis packages."""

from __future__ import annotations

import argparse
import sys
import warnings

from recipe.cli.common import _positive
from recipe.cli.data import cmd_data
from recipe.cli.report import cmd_bench, cmd_claims, cmd_export, cmd_import, cmd_report
from recipe.cli.run import _CONFIG_KEYS, _TrainHelp, cmd_didactic, cmd_env_info, cmd_train
from recipe.cli.sweep import _results_folder, cmd_sweep_compact, cmd_sweep_plan, cmd_sweep_run, cmd_sweep_status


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

    p = sub.add_parser("claims", help="the paper's claims measured on results stores: statistic, 95%% interval over the seeds, verdict")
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
        from sweeps import SpecError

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
