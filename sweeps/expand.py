"""A spec's runs: its grid's cells (conditionals, zips and exclusions applied) and, per cell, a run
config for each seed, in a stable order and each once (by run_id); and the keys it sets that no run
reads."""

from __future__ import annotations

from typing import Any

from pydantic import ValidationError

from recipe.config import RunConfig
from sweeps.spec import SpecError, SweepSpec, _matches, _product


def cells(spec: SweepSpec) -> list[dict[str, Any]]:
    """The grid's combinations (fixed settings included, seeds not), exclusions dropped. A
    conditional's `when` and an `exclude` rule see every key a run has, from `fixed`, `grid`, `zip`
    or an earlier conditional alike."""
    combos = _product(spec.grid)
    for group in spec.zip:
        combos = [{**c, **values} for c in combos for values in group]
    combos = [{**spec.fixed, **c} for c in combos]
    for cond in spec.conditional:
        combos = [{**c, **extra} for c in combos for extra in (_product(cond.grid) if _matches(c, cond.when) else [{}])]
    out = [c for c in combos if not any(_matches(c, rule) for rule in spec.exclude)]
    if not out:
        raise SpecError(f"{spec._path or f'spec {spec.name!r}'}: the grid is empty (every run excluded?)")
    return out


def run_config(spec: SweepSpec, values: dict[str, Any]) -> RunConfig:
    try:
        return RunConfig(**values)
    except ValidationError as exc:
        where = spec._path or f"spec '{spec.name}'"
        raise SpecError(f"{where}: the run {values} is invalid: {exc.errors()[0]['msg'].removeprefix('Value error, ')}") from None


def unread_keys(spec: SweepSpec) -> dict[str, str]:
    """The keys the spec sets that no run of it reads (each run takes the field's default), with who
    would read each: a typo'd axis choice or a value for an option the study never chooses."""
    from recipe.config import unread_fields

    unread: dict[str, str] = {}
    read: set[str] = set()
    for cell in cells(spec):
        found = unread_fields(run_config(spec, {**cell, "seed": spec.seed_list[0]}), cell)
        read |= set(cell) - set(found)
        unread.update(found)
    return {key: who for key, who in unread.items() if key not in read}


def expand(spec: SweepSpec) -> list[RunConfig]:
    """Every run of a grid study, in a stable order, each once (by run_id). A search study's runs
    are chosen as it goes (jobs.search); adaptive seeds: every run up to `max` seeds, of which
    analysis.adaptive.runs_now picks those the store calls for."""
    return list(iter_runs(spec))


def iter_runs(spec: SweepSpec, wanted: set[str] | None = None):
    """expand's runs one at a time (those in `wanted` only, if given): a million-run plan holds none."""
    if spec.search:
        raise SpecError(f"spec '{spec.name}': a search study has no fixed list of runs; Optuna picks them as it goes")
    seen: set[str] = set()
    seeds = spec.seed_list
    valid = [s for s in seeds if _valid_seed(s)]
    for cell in cells(spec):
        first = run_config(spec, {**cell, "seed": seeds[0]})
        # A cell's seeds differ in the seed alone, which no other check reads: validated once per cell
        ok = iter(first.with_seeds(valid))
        for seed in seeds:
            cfg = next(ok) if _valid_seed(seed) else run_config(spec, {**cell, "seed": seed})
            run_id = cfg.run_id()
            if run_id not in seen and (wanted is None or run_id in wanted):
                seen.add(run_id)
                yield cfg


def _valid_seed(seed: Any) -> bool:
    return isinstance(seed, int) and not isinstance(seed, bool) and 0 <= seed < 2**63
