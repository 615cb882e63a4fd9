"""Sweeps: the declarative YAML study specs, their expansion into run configs, and each run's
state given what a store holds."""

MAX_RUNS = 1_000_000  # the most runs a spec may have unless --max-runs says more


class SpecError(ValueError):
    """A malformed spec: the message names the file and the key path."""


def too_many_runs(path, size: int, max_runs: int) -> SpecError:
    return SpecError(f"{path}: the grid has up to {size:,} runs, more than --max-runs {max_runs:,}; split the study or raise the limit")
