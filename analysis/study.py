"""A study as it stands: its spec, its runs (for adaptive seeds, those its store's results call for
so far; for a search, the trials asked so far) and its results store, and each run's state there.
Here, above the store (jobs) and the statistics (analysis.ranking) that an adaptive plan reads."""

from __future__ import annotations

import warnings

from sweeps.plan import dataset_changes, planned, run_states, state_counts


def load_study(spec_path: str, results: str | None = None, max_runs: int | None = None):
    """The spec, its runs (for a search: those of the trials asked so far; for adaptive seeds: the
    seeds the store's results call for so far) and its results store
    (`results`, default results/<spec name>)."""
    from pathlib import Path

    from jobs.store import ResultsStore
    from sweeps.spec import SpecError, expand, load_spec, unread_keys

    spec = load_spec(spec_path, **({} if max_runs is None else {"max_runs": max_runs}))  # None: load_spec's own bound
    if not spec.search:
        for key, who in unread_keys(spec).items():
            warnings.warn(
                f"{spec_path}: '{key}' is read by no run of this study (only {who} reads it): every run takes its default", stacklevel=2
            )
    if results and Path(results).exists() and not Path(results).is_dir():
        raise SpecError(f"--results {results}: is a file; give a results folder (default results/{spec.name})")
    store = ResultsStore(results or f"results/{spec.name}")
    if spec.search:
        from jobs.search import known_runs

        return spec, known_runs(spec, store), store
    from analysis.adaptive import flat, is_adaptive, study_configurations

    if is_adaptive(spec):  # the seeds each configuration has, given what the store holds
        return spec, flat(study_configurations(spec, store)), store
    return spec, expand(spec), store


def study_states(spec, runs, store) -> tuple[dict[str, str], dict[str, int], dict[str, str]]:
    """run_id -> done | diverged | stale | failed | lost | missing, the counts, and run_id -> why a
    stale run's dataset changed: `plan`, `status` and `run` all count with this."""
    rows = store.statuses(extra=("dataset_version", "dataset_checksum"))
    stored = {run_id: entry["status"] for run_id, entry in rows.items()}
    changed = dataset_changes(runs, rows)
    states = run_states(runs, stored, changed)
    return states, state_counts(states, stored, planned(spec, runs)), changed
