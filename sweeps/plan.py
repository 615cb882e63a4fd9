"""Plan: a study's runs against what a results store holds. One rule for every command that says
how far a study is (`recipe sweep plan / status / run`, the report's completion)."""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping
from typing import Any

from sweeps.run_table import RunTable

# lost: its worker died every time it was tried; stale: it finished on a dataset that has since changed
STATES = ("done", "diverged", "stale", "failed", "lost", "missing")


def dataset_changes(runs: RunTable, stored: Mapping[str, Mapping[str, Any]]) -> dict[str, str]:
    """run_id -> why its stored result is on other data than its dataset holds now (recipe.data.identity),
    for each finished run (done or diverged) whose recorded dataset checksum or tier version differs."""
    contents: dict[tuple, Any] = {}
    verdicts: dict[tuple, str] = {}  # (task, dataset, size, recorded version, checksum) -> why
    changes = {}
    columns = (runs.column(name) for name in ("task", "dataset", "dataset_size", "mode"))
    for run_id, task, dataset, size, mode in zip(runs.ids, *columns, strict=True):
        row = stored.get(run_id)
        if row is None or row.get("status") not in ("ok", "diverged") or mode == "online":
            continue
        seen = (task, dataset, size, row.get("dataset_version") or "", row.get("dataset_checksum") or "")
        verdict = verdicts.get(seen)
        if verdict is None:  # once per dataset and recorded version: a million runs share a few
            from recipe.data.identity import now, recorded_version

            key, version, checksum = (task, dataset, size), str(seen[3]), str(seen[4])
            if key not in contents:
                contents[key] = now(*key)
            verdict = verdicts[seen] = contents[key].change(recorded_version(task, version, checksum), checksum)
        if verdict:
            changes[run_id] = f"{task}/{dataset}: {verdict}"
    return changes


def run_states(runs: RunTable, stored: Mapping[str, str], changed: Mapping[str, str] | None = None) -> dict[str, str]:
    """run_id -> done | diverged | stale | failed | lost | missing, from the stored status of each run_id
    (ok is done) and `changed` (dataset_changes: those are stale). A run's code version is in its
    provenance: a new commit does not undo finished runs; a changed dataset does."""
    states = {}
    for run_id in runs.ids:
        status = stored.get(run_id)
        state = "missing" if status is None else ("done" if status == "ok" else status)
        states[run_id] = "stale" if changed and run_id in changed else state
    return states


def state_counts(states: Mapping[str, str], stored: Mapping[str, str], planned: int | None = None) -> dict[str, int]:
    """How many runs are in each state, with `missing` = planned minus the rest (a search plans
    more runs than it has chosen) and `not_in_spec` = stored runs the study no longer has."""
    seen = Counter(states.values())  # one pass: a million-run study's status counts it
    counts = {k: seen[k] for k in STATES if k != "missing"}
    counts["missing"] = (len(states) if planned is None else planned) - sum(counts.values())
    counts["not_in_spec"] = len(set(stored) - set(states))
    return counts


def stale_reasons(changed: Mapping[str, str]) -> dict[str, int]:
    """Each reason runs are stale, with how many runs it covers."""
    return dict(Counter(changed.values()))


def planned(spec, runs) -> int:
    """Runs the study will have: a search's are its cells x trials x seeds, most not chosen yet."""
    if not spec.search:
        return len(runs)
    from sweeps.expand import cells

    return len(cells(spec)) * spec.search.trials * len(spec.seed_list)


def axis_counts(runs: RunTable, done: Mapping[str, str] | None = None) -> dict[str, dict[str, Any]]:
    """For every key of the table (the spec's axes, a search's params, the seed): how many runs take
    each of its values ("-" where a run does not read it); with `done` (run_id -> state), as
    {"done": n, "total": n} per value."""
    if done is None:
        return {key: runs.counts(key) for key in runs.keys}
    import numpy as np

    finished = np.fromiter((done[r] == "done" for r in runs.ids), bool, len(runs))
    out = {}
    for key in runs.keys:
        total, of_done = runs.counts(key), runs.counts(key, finished)
        out[key] = {value: {"done": of_done.get(value, 0), "total": n} for value, n in total.items()}
    return out


def table_keys(spec) -> list[str]:
    """The keys a plan shows per run: the spec's axes, a search's params and the seed."""
    return spec.axes + (list(spec.search.params) if spec.search else []) + ["seed"]


def failures(store, states: Mapping[str, str], most: int = 10) -> list[dict]:
    """The study's failed and lost runs with the last line of their error (the first `most`)."""
    bad = [run_id for run_id, state in states.items() if state in ("failed", "lost")]
    if not bad:
        return []
    stored = store.statuses(extra=("error",), curves=False)
    return [
        {"run_id": r, "status": states[r], "error": (str(stored[r].get("error") or "").strip().splitlines() or [""])[-1][:300]}
        for r in bad[:most]
    ]
