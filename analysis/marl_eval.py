"""marl-eval's JSON, the interchange format of OG-MARL, BenchMARL and Mava: out (`export`) and in
(`load_baseline`, drawn beside our runs by `recipe report --baseline`).

Layout (marl-eval's README): environment -> task -> algorithm -> run -> step -> metric -> [values],
every step with its `step_count`, and per run an `absolute_metrics` entry. Ours:
- environment: the task's family (mamujoco, mpe, smax, matrix); task: `<task>/<dataset>`;
- algorithm: a design cell with its hyperparameters, `<decomposition>+<value>+<extraction>+<normalization>`
  then `alpha=<a>` and, for IQL, `tau=<t>` (no commas: marl-eval refuses them); everything else of
  its config is in the side table `<FILE>.algorithms.json` (algorithm -> settings), and a cell whose
  other settings differ between runs gets a short hash of them, so no two configurations merge;
- run: `seed_<seed>`; steps: `step_<k>` at each evaluation, step_count = updates so far;
- metrics: `episode_return` (raw team return, mean over evaluation episodes) and, where the run was
  scored, `normalized_return` (ours: (J - min) / (max - min) with the paper's or the tiers' reference);
  absolute_metrics: the best evaluation during training, as the paper's bars use.
marl-eval normalises what you name in `metrics_to_normalize` by the min and max present in the file.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pandas as pd

from analysis.results import Results
from recipe.config import EXECUTION_FIELDS, RunConfig, flagged

CELL = ("decomposition", "value_learning", "extraction", "normalization")
PER_RUN = {"task", "dataset", "seed", "layout", *EXECUTION_FIELDS}
FAMILIES = (("smax", ("3m", "2s3z", "terran_", "zerg_", "protoss_")), ("mpe", ("simple_",)), ("matrix", ("two_step",)))


def environment(task: str) -> str:
    return next((family for family, prefixes in FAMILIES if task.startswith(prefixes)), "mamujoco")


def _settings(row: pd.Series) -> dict:
    fields = [f for f in RunConfig.model_fields if f not in PER_RUN and f in row.index]
    return {f: (None if pd.isna(row[f]) else row[f].item() if hasattr(row[f], "item") else row[f]) for f in fields}


def algorithm_names(runs: pd.DataFrame) -> tuple[pd.Series, dict[str, dict]]:
    """Each run's marl-eval algorithm name, and the side table of every name's settings."""
    settings = runs.apply(_settings, axis=1)
    base = runs.apply(
        lambda r: (
            "+".join(str(r[c]) for c in CELL)
            + f" alpha={r['alpha']:g}"
            + (f" tau={r['expectile']:g}" if r["value_learning"] == "iql" else "")
        ),
        axis=1,
    )
    blob = settings.map(lambda s: json.dumps(s, sort_keys=True, default=str))
    clashing = blob.groupby(base).transform("nunique") > 1
    digest = blob.map(lambda b: hashlib.sha256(b.encode()).hexdigest()[:8])
    names = base.where(~clashing, base + " h=" + digest)
    table = {name: json.loads(b) for name, b in zip(names, blob, strict=True)}
    return names, table


def export(results: Results, out: str | Path) -> dict:
    """Write `out` (marl-eval JSON) and `out`.algorithms.json; returns counts of what went in."""
    from recipe.io import atomic_write

    runs = results.runs[results.runs["status"].isin(["ok", "diverged"])].copy()
    if runs.empty:
        raise ValueError(f"{results.root}: no finished runs to export")
    runs["algorithm"], table = algorithm_names(runs)
    curves = results.curves
    evals = curves[curves["eval_return_mean"].notna()] if "eval_return_mean" in curves else curves.iloc[:0]
    by_run = {run_id: group.sort_values("step") for run_id, group in evals.groupby("run_id")}
    data: dict = {}
    for row in runs.itertuples(index=False):
        steps = {}
        for k, ev in enumerate(by_run.get(row.run_id, pd.DataFrame()).itertuples(index=False)):
            metrics = {"step_count": int(ev.step), "episode_return": [float(ev.eval_return_mean)]}
            if pd.notna(getattr(ev, "eval_normalized_mean", float("nan"))):
                metrics["normalized_return"] = [float(ev.eval_normalized_mean)]
            steps[f"step_{k}"] = metrics
        absolute = {"episode_return": [float(row.best_eval_return_mean)]} if pd.notna(row.best_eval_return_mean) else {}
        if pd.notna(getattr(row, "best_eval_normalized_mean", float("nan"))):
            absolute["normalized_return"] = [float(row.best_eval_normalized_mean)]
        if not absolute:
            continue
        steps["absolute_metrics"] = absolute
        task = f"{row.task}/{row.dataset}".lower()
        data.setdefault(environment(row.task), {}).setdefault(task, {}).setdefault(row.algorithm, {})[f"seed_{row.seed}"] = steps
    out = Path(out)
    atomic_write(out, lambda tmp: Path(tmp).write_text(json.dumps(data)))
    side = out.with_name(out.name.removesuffix(".json") + ".algorithms.json")
    atomic_write(side, lambda tmp: Path(tmp).write_text(json.dumps(table, indent=1, sort_keys=True, default=str)))
    n_runs = sum(len(r) for tasks in data.values() for algos in tasks.values() for r in algos.values())
    return {"path": str(out), "algorithms": str(side), "environments": len(data), "runs": n_runs, "cells": len(table)}


# What each producer calls the team return: ours and marl-eval's examples, OG-MARL's evaluator and
# Mava (`mean_episode_return`), BenchMARL (`return`). The first a file has is read.
RETURN_METRICS = ("episode_return", "mean_episode_return", "return")


class NoMetric(ValueError):
    """A baseline file holds none of the metrics asked for: its section is skipped, the report goes on."""


def load_baseline(path: str | Path, metric: str | None = None) -> pd.DataFrame:
    """Published marl-eval results, one row per (environment, task, algorithm, run) with the run's
    absolute return (`episode_return`: the metric named, else the first of RETURN_METRICS the
    file has), from absolute_metrics, else the run's own last step (runs may have different numbers
    of steps). NoMetric if no run has it."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"--baseline {path}: not a readable marl-eval JSON file ({exc})") from None
    if not isinstance(data, dict):
        raise ValueError(f"--baseline {path}: not marl-eval's environment -> task -> algorithm -> run layout")
    names = (metric,) if metric else RETURN_METRICS
    found = _metric_names(data)
    chosen = next((n for n in names if n.lower() in found), None)
    if chosen is None:
        raise NoMetric(
            f"--baseline {path}: no run has {' or '.join(names)} (its metrics: {', '.join(sorted(found)) or 'none'}); "
            "name one with --baseline-metric"
        )
    rows = []
    for env, tasks in data.items():
        if not isinstance(tasks, dict):
            raise ValueError(f"--baseline {path}: environment '{env}' is not environment -> task -> algorithm -> run")
        for task, algorithms in tasks.items():
            for algorithm, runs in algorithms.items():
                for run, steps in runs.items():
                    value = _absolute_return(steps, chosen.lower())
                    if value is not None:
                        row = {"environment": env.lower(), "task": task.lower(), "algorithm": algorithm, "run": run}
                        rows.append({**row, "episode_return": value, "metric": chosen, "steps": len(_steps(steps))})
    return pd.DataFrame(rows)


def _metric_names(data: dict) -> set[str]:
    """Every metric name (lower case) in the file's steps and absolute_metrics."""
    names = set()
    for tasks in data.values():
        for algorithms in tasks.values() if isinstance(tasks, dict) else []:
            for runs in algorithms.values() if isinstance(algorithms, dict) else []:
                for steps in runs.values() if isinstance(runs, dict) else []:
                    for entry in steps.values() if isinstance(steps, dict) else []:
                        names |= {k.lower() for k in entry if k != "step_count"} if isinstance(entry, dict) else set()
    return names


def _steps(steps: dict) -> list[dict]:
    """A run's step entries in training order: by step_count, else by the number in `step_<k>`."""
    entries = [(k, v) for k, v in steps.items() if k.lower().startswith("step") and isinstance(v, dict)]

    def order(item):
        key, entry = item
        digits = "".join(c for c in key if c.isdigit())
        return (float(entry.get("step_count", digits or 0)), int(digits or 0))

    return [v for _, v in sorted(entries, key=order)]


def _absolute_return(steps: dict, metric: str) -> float | None:
    absolute = next((v for k, v in steps.items() if "absolute" in k.lower()), None)
    for source in ([absolute] if absolute else []) + _steps(steps)[-1:]:
        values = {k.lower(): v for k, v in source.items()}.get(metric)
        if values is not None:
            values = values if isinstance(values, list) else [values]
            return float(sum(values) / len(values))
    return None


def beside_ours(runs: pd.DataFrame, baseline: pd.DataFrame) -> pd.DataFrame:
    """Per task both have (a baseline task matches `<task>/<dataset>` or `<task>`): the baseline's
    algorithms and our design cells, each the mean over runs of its best raw team return."""
    ours = runs[runs["status"].isin(["ok", "diverged"])].dropna(subset=["best_eval_return_mean"]).copy()
    ours["key"] = (ours["task"] + "/" + ours["dataset"]).str.lower()
    rows = []
    for task, group in baseline.groupby("task"):
        mine = ours[(ours["key"] == task) | (ours["task"].str.lower() == task)]
        if mine.empty:
            continue
        for algorithm, g in group.groupby("algorithm"):
            mean = g["episode_return"].mean()
            rows.append({"task": task, "source": "baseline", "method": algorithm, "episode_return": mean, "runs": len(g)})
        settings = [*CELL, *(k for k in flagged("tunable") if k in mine)]
        per_setting = mine.groupby(settings, dropna=False)["best_eval_return_mean"].agg(["mean", "size"])
        for cell, g in per_setting.reset_index().groupby(list(CELL)):  # the best hyperparameters of each cell
            best = g.loc[g["mean"].idxmax()]
            row = {"task": task, "source": "marl-recipe", "method": "+".join(cell)}
            rows.append({**row, "episode_return": best["mean"], "runs": int(best["size"])})
    return pd.DataFrame(rows, columns=["task", "source", "method", "episode_return", "runs"])
