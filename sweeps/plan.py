"""Plan: a study's runs against what a results store holds. One rule for every command that says
how far a study is (`recipe sweep plan / status / run`, the report's completion)."""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from recipe.config import RunConfig

STATES = ("done", "diverged", "failed", "lost", "missing")  # lost: its worker died every time it was tried


def run_states(runs: Iterable[RunConfig], stored: Mapping[str, str]) -> dict[str, str]:
    """run_id -> done | failed | diverged | lost | missing, from the stored status of each run_id (ok is
    done). A run's code version is in its provenance: a new commit does not undo finished runs."""
    states = {}
    for run in runs:
        status = stored.get(run.run_id())
        states[run.run_id()] = "missing" if status is None else ("done" if status == "ok" else status)
    return states


def state_counts(states: Mapping[str, str], stored: Mapping[str, str], planned: int | None = None) -> dict[str, int]:
    """How many runs are in each state, with `missing` = planned minus the rest (a search plans
    more runs than it has chosen) and `stale` = stored runs the study no longer has."""
    counts = {k: sum(v == k for v in states.values()) for k in STATES if k != "missing"}
    counts["missing"] = (len(states) if planned is None else planned) - sum(counts.values())
    counts["stale"] = len(set(stored) - set(states))
    return counts
