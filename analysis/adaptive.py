"""Adaptive seeds: `seeds: {min, max, until_resolved: {axis, within, confidence, tolerance}}`.

Every cell runs seeds 0..min-1. Then, round by round, each configuration (the cells sharing the
values of `within`) whose order of `axis`'s options analysis.ranking.resolutions does not call
resolved or a tie gets its next seed in every cell, up to `max`.

Every decision is read from the stored results alone: a configuration at n seeds is decided on
exactly its stored runs at seeds < n. So the seeds a study has are a function of its store, and
a resume, a second driver or a crash (kill -9) replays the same decisions; a finished study runs
nothing. A configuration whose runs at seeds < n are not all finished waits (pending), and one
with a failed or lost run among them is blocked until `--retry-failed` reruns it.
"""

from __future__ import annotations

import json
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import pandas as pd

from recipe.config import RunConfig
from sweeps.expand import expand
from sweeps.spec import SweepSpec

FINISHED = ("ok", "diverged")  # a diverged run is a result: it has a score to rank


@dataclass
class Configuration:
    key: dict[str, Any]  # the values of the `within` keys
    seeds: int  # its runs are its cells' seeds 0..seeds-1
    state: str  # resolved | tie | max (stopped), pending | blocked (waiting on its runs at seeds < `seeds`)
    runs: list[RunConfig]


def is_adaptive(spec: SweepSpec) -> bool:
    return spec.adaptive


def stored_runs(store) -> pd.DataFrame:
    """The store's runs rows as analysis.results.load(store).runs has them, without reading the curves."""
    from analysis.results import runs_frame

    return runs_frame(store.read_table("runs")[0] if store.runs_dir.is_dir() else None)


def _label(values: tuple) -> tuple[str, ...]:
    # the key as text: a DataFrame's numpy values and a config's Python values then compare equal
    return tuple(str(v) for v in values)


def _by_configuration(spec: SweepSpec) -> dict[tuple, list[tuple[str, RunConfig]]]:
    """Every run up to `max` seeds with its run id (expand's order: cell by cell, seed by seed), per configuration."""
    within = spec.seeds.until_resolved.within
    groups: dict[tuple, list[tuple[str, RunConfig]]] = {}
    for cfg in expand(spec):
        groups.setdefault(_label(tuple(getattr(cfg, k) for k in within)), []).append((cfg.run_id(), cfg))
    return groups


def configurations(spec: SweepSpec, runs: pd.DataFrame, decide: Callable | None = None) -> list[Configuration]:
    """Each configuration's seeds and state, given the stored `runs` (stored_runs). Rounds as the
    study runs them: every open configuration at n seeds is decided on its runs at seeds < n, and
    an unresolved one below `max` goes on to n + 1. `decide`: resolutions' stand-in, for tests."""
    if decide is None:
        from analysis.ranking import resolutions as decide
    rule, top = spec.seeds.until_resolved, spec.seeds.max
    status = dict(zip(runs["run_id"], runs["status"], strict=True)) if len(runs) else {}
    groups = _by_configuration(spec)
    seeds = dict.fromkeys(groups, spec.seeds.min)
    state: dict[tuple, str] = {}
    open_ = list(groups)
    while open_:
        ready = []
        for key in open_:
            states = [status.get(i) for i, c in groups[key] if c.seed < seeds[key]]
            if any(s in ("failed", "lost") for s in states):
                state[key] = "blocked"
            elif not all(s in FINISHED for s in states):
                state[key] = "pending"
            else:
                ready.append(key)
        if not ready:
            break
        # one call for every configuration at this round: resolutions decides each on its own rows
        ids = {i for key in ready for i, c in groups[key] if c.seed < seeds[key]}
        verdicts = decide(runs[runs["run_id"].isin(ids)], rule.axis, rule.within, rule.confidence, rule.tolerance)
        said = {_label(tuple(row[k] for k in rule.within)): row["state"] for _, row in verdicts.iterrows()}
        open_ = []
        for key in ready:
            verdict = said.get(key, "unresolved")  # no scores to rank: more seeds cannot hurt
            if verdict in ("resolved", "tie"):
                state[key] = verdict
            elif seeds[key] >= top:
                state[key] = "max"
            else:
                seeds[key] += 1
                open_.append(key)
    out = []
    for key, group in groups.items():
        first = group[0][1]
        values = {k: json.loads(json.dumps(getattr(first, k), default=str)) for k in rule.within}
        out.append(Configuration(values, seeds[key], state[key], [c for _, c in group if c.seed < seeds[key]]))
    return out


_LAST: dict[tuple, list[Configuration]] = {}  # one study's configurations, while its store's files are unchanged


def study_configurations(spec: SweepSpec, store) -> list[Configuration]:
    """configurations() on the store's runs, computed once per state of its files (plan and status
    read them twice: for the runs, then to show each configuration)."""
    try:
        files = tuple((f.name, f.stat().st_size, f.stat().st_mtime_ns) for f in store.files(store.runs_dir))
    except FileNotFoundError:  # a compaction moved a file meanwhile: read as it stands, uncached
        return configurations(spec, stored_runs(store))
    key = (spec.model_dump_json(), str(store.root.resolve()), files)
    if key not in _LAST:
        _LAST.clear()
        _LAST[key] = configurations(spec, stored_runs(store))
    return _LAST[key]


def runs_now(spec: SweepSpec, runs: pd.DataFrame, decide: Callable | None = None) -> list[RunConfig]:
    """The study's runs given the stored `runs`: each configuration's cells at the seeds it has now."""
    return flat(configurations(spec, runs, decide))


def flat(configs: list[Configuration]) -> list[RunConfig]:
    """Their runs, configuration by configuration (each in expand's order), each once."""
    return list({c.run_id(): c for conf in configs for c in conf.runs}.values())


def bounds(spec: SweepSpec) -> tuple[int, int]:
    """How many runs the study has at the fewest seeds (min) and at the most (max)."""
    configs = expand(spec)
    return sum(c.seed < spec.seeds.min for c in configs), len(configs)


def running(store, configs: list[Configuration], ttl: float | None = None) -> set[int]:
    """The indices of pending configurations with a missing run another driver is training now (a
    claim whose heartbeat is fresh, jobs.claims)."""
    from jobs.claims import TTL

    folder, ttl, out = store.root / ".claims", ttl or TTL, set()
    for i, conf in enumerate(configs):
        if conf.state != "pending":
            continue
        for cfg in conf.runs:
            path = folder / cfg.run_id()
            try:
                claim = json.loads(path.read_text() or "{}")
                fresh = time.time() - path.stat().st_mtime <= ttl
            except (FileNotFoundError, json.JSONDecodeError):
                continue
            if claim.get("state") == "running" and fresh:
                out.add(i)
                break
    return out


def summary(spec: SweepSpec, store) -> dict[str, Any]:
    """For plan and status: the rule, the study's size at min and max seeds, and per configuration
    its `within` values, seeds and state (a pending one is `running` where a driver has its runs)."""
    configs = study_configurations(spec, store)
    live = running(store, configs)
    rows = [{**c.key, "seeds": c.seeds, "state": "running" if i in live else c.state} for i, c in enumerate(configs)]
    low, high = bounds(spec)
    rule = spec.seeds.until_resolved
    return {
        **spec.seeds.model_dump(exclude={"until_resolved"}),
        **rule.model_dump(),
        "min_runs": low,
        "max_runs": high,
        "states": dict(Counter(r["state"] for r in rows)),
        "configurations": rows,
    }


WHY = {
    "resolved": "resolved: the order is stable",
    "tie": "tie: equal within the tolerance",
    "max": "max: unresolved at max seeds",
    "pending": "pending: its runs at these seeds are to run",
    "running": "running: a driver is training its runs",
    "blocked": "blocked: a failed or lost run (--retry-failed reruns it)",
}


def lines(info: dict[str, Any], most: int = 40) -> list[str]:
    """`recipe sweep status`'s lines for adaptive seeds: the rule, counts, and each configuration's seeds and why."""
    rows = info["configurations"]
    states = ", ".join(f"{n} {k}" for k, n in info["states"].items())
    out = [
        f"  seeds            {info['min']}..{info['max']} per configuration of {', '.join(info['within']) or 'the study'}, until "
        f"{info['axis']}'s order is resolved (confidence {info['confidence']:g}, tolerance {info['tolerance']:g}): "
        f"{len(rows)} configurations ({states})"
    ]
    keys = [" ".join(f"{k}={r[k]}" for k in info["within"]) or "(all)" for r in rows[:most]]
    width = max(map(len, keys), default=0)
    for key, r in zip(keys, rows, strict=False):
        out.append(f"    {key:<{width}}  {r['seeds']} seeds  {WHY[r['state']]}")
    if len(rows) > most:
        out.append(f"    ... and {len(rows) - most} more (recipe sweep status SPEC --json lists them)")
    return out


def run_rounds(todo: list[RunConfig], train: Callable[[list[RunConfig]], dict], next_round: Callable[[set[str]], list[RunConfig]]) -> dict:
    """Train `todo`, re-expand from the store (`next_round(tried)`: what is to run now, leaving out
    the failed runs already tried in this call), and again, until nothing is to run. A round that
    trains nothing stops: what is left is in flight with another driver, which goes on from there."""
    total: dict[str, float] = {"rounds": 0}
    tried: set[str] = set()
    while todo:
        counts = train(todo)
        total["rounds"] += 1
        for k, v in counts.items():
            total[k] = total.get(k, 0) + v
        tried |= {c.run_id() for c in todo}
        if not sum(counts.get(k, 0) for k in ("ok", "diverged", "failed", "lost")):
            break
        todo = next_round(tried)
    return {k: round(v, 2) if isinstance(v, float) else v for k, v in total.items()}
