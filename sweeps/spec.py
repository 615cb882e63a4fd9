"""The study spec: one YAML file, validated by a pydantic model (its keys and values by
sweeps/checks.py), expanded into RunConfigs by sweeps/expand.py.

    name: figure_main
    fixed: {num_updates: 500000, eval_every: 50000}   # every run
    grid: {decomposition: [cen, mix, vdn, dec], alpha: [0.1, 1.0]}   # cartesian product
    conditional:                                     # axes that apply only where `when` holds
      - when: {value_learning: iql}
        grid: {expectile: [0.7, 0.9]}
    zip:                                             # groups of values that vary together
      - [{task: 2ant, dataset: expert}, {task: 3hopper, dataset: expert}]
    exclude: [{decomposition: dec, extraction: awr}]  # a run matching every key is dropped
    seeds: 8                                         # 0..7, or a list, or adaptive (analysis/adaptive.py):
    # seeds: {min: 3, max: 8, until_resolved: {axis: decomposition, within: [task, value_learning, extraction],
    #         confidence: 0.95, tolerance: 0.01}}        #   more seeds only where the axis's order is unresolved
    resources: {cpus: 1, gpus: 0}
    pack: auto                                       # runs per task that share one graph: auto (measured), or N
    search:                                          # optional: Optuna picks these per design cell
      trials: 16                                     #   trials per cell, each over every seed
      params: {alpha: {low: 0.03, high: 10, log: true}, expectile: {low: 0.5, high: 0.99}}
      objective: best_eval_normalized_mean           #   a runs column, averaged over the seeds

A value in `when` or `exclude` may be a list: it matches any of its values. Both see every key a
run has (fixed, grid, zip, an earlier conditional); a key that none of them sets is refused. Every key is a
RunConfig field and every value (in `when`, `exclude` and `zip` too) is checked against that
field's type before anything runs, tasks and their datasets included; the entries of one `zip`
group have the same keys; a key given twice in the YAML is refused; a grid larger than
`max_runs` (default one million) is refused before it is expanded. An error names the file, the
key path and the allowed values.
"""

from __future__ import annotations

import difflib
import itertools
import math
from collections import Counter
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, ValidationError, field_validator, model_validator

from sweeps import MAX_RUNS, SpecError, too_many_runs
from sweeps.checks import MAX_VALUES, check_dataset, check_grid, check_key, check_match, check_value, expanded_size


class Conditional(BaseModel):
    model_config = ConfigDict(extra="forbid")
    when: dict[str, Any]
    grid: dict[str, list[Any]]


class Resources(BaseModel):
    model_config = ConfigDict(extra="forbid")
    cpus: float = Field(1.0, gt=0)
    gpus: float = Field(0.0, ge=0)
    timeout_s: float | None = Field(None, gt=0)  # a run (a pack) past it is stopped and stored as failed: timeout


OBJECTIVES = ("best_eval_normalized_mean", "eval_normalized_mean", "best_eval_return_mean", "eval_return_mean")


class SearchParam(BaseModel):
    """A range (`low`, `high`, `log`) for a number, or `choices`."""

    model_config = ConfigDict(extra="forbid")
    low: float | None = None
    high: float | None = None
    log: bool = False
    choices: list[Any] | None = None

    @model_validator(mode="after")
    def _range_or_choices(self) -> SearchParam:
        if self.choices is not None:
            if not self.choices or self.low is not None or self.high is not None:
                raise ValueError("give either a non-empty `choices` list or `low` and `high`")
        elif self.low is None or self.high is None or not self.low < self.high or (self.log and self.low <= 0):
            raise ValueError("a range needs low < high (and low > 0 with log: true)")
        return self


class Search(BaseModel):
    """Optuna search: `trials` hyperparameter points per design cell (every combination of the
    grid), each trained over every seed; the objective is the seeds' mean of a runs column."""

    model_config = ConfigDict(extra="forbid")
    trials: int = Field(gt=0)
    params: dict[str, SearchParam]
    objective: Literal[OBJECTIVES] = "best_eval_normalized_mean"  # type: ignore[valid-type]
    direction: Literal["maximize", "minimize"] = "maximize"
    sampler: Literal["tpe", "random"] = "tpe"
    seed: int = 0

    @field_validator("params")
    @classmethod
    def _params(cls, v: dict[str, SearchParam]) -> dict[str, SearchParam]:
        if not v:
            raise ValueError("search.params: name at least one config key to search")
        for key, param in v.items():
            check_key(key, f"search.params.{key}")
            for value in param.choices or [param.low, param.high]:
                check_value(key, value, f"search.params.{key}")
        return v


class UntilResolved(BaseModel):
    """Where adaptive seeds stop: the order of `axis`'s options within each configuration (the runs
    sharing the values of `within`) is resolved at `confidence`, or a tie within `tolerance`."""

    model_config = ConfigDict(extra="forbid")
    axis: str
    within: list[str]
    confidence: float = Field(0.95, gt=0.5, lt=1)
    tolerance: float = Field(0.01, ge=0)


class AdaptiveSeeds(BaseModel):
    """Seeds 0..min-1 of every run, then one more per round where the ranking is unresolved, up to max."""

    model_config = ConfigDict(extra="forbid")
    min: int = Field(ge=1)
    max: int = Field(ge=1)
    until_resolved: UntilResolved


class SweepSpec(BaseModel):
    model_config = ConfigDict(extra="forbid")
    name: str = Field(pattern=r"^[A-Za-z0-9_.-]+$", max_length=100)  # results/<name>: a folder name every filesystem takes
    fixed: dict[str, Any] = {}
    grid: dict[str, list[Any]] = {}
    conditional: list[Conditional] = []
    zip: list[list[dict[str, Any]]] = []
    exclude: list[dict[str, Any]] = []
    seeds: int | list[int] | AdaptiveSeeds = 1
    resources: Resources = Resources()
    pack: Annotated[int, Field(ge=1)] | Literal["auto"] = "auto"  # runs per task sharing one graph; auto: as many as measured faster here
    search: Search | None = None
    _path: str = PrivateAttr("")  # the file it was read from, for error messages

    @model_validator(mode="after")
    def _searched_keys_are_not_also_fixed(self) -> SweepSpec:
        if self.search:
            for key in self.search.params:
                if key in self.fixed or key in self.axes:
                    raise ValueError(f"search.params.{key}: also set by the grid or `fixed`; a key is either searched or given")
        return self

    @field_validator("name")
    @classmethod
    def _name(cls, v: str) -> str:
        if v in (".", ".."):  # results/<name> would be results/ itself or the current folder
            raise ValueError(f"'{v}' is not a study name: give one path component, e.g. design_space")
        return v

    @field_validator("fixed")
    @classmethod
    def _fixed(cls, v: dict[str, Any]) -> dict[str, Any]:
        for key, value in v.items():
            check_key(key, f"fixed.{key}")
            check_value(key, value, f"fixed.{key}")
        return v

    @field_validator("grid")
    @classmethod
    def _grid(cls, v: dict[str, list[Any]]) -> dict[str, list[Any]]:
        return check_grid(v, "grid")

    @field_validator("conditional")
    @classmethod
    def _conditional(cls, v: list[Conditional]) -> list[Conditional]:
        for i, cond in enumerate(v):
            check_match(cond.when, f"conditional[{i}].when")
            check_grid(cond.grid, f"conditional[{i}].grid")
        return v

    @field_validator("zip")
    @classmethod
    def _zip(cls, v: list[list[dict[str, Any]]]) -> list[list[dict[str, Any]]]:
        for i, group in enumerate(v):
            if not group:
                raise ValueError(f"zip[{i}]: an empty group leaves no runs")
            for j, values in enumerate(group):
                if set(values) != set(group[0]):
                    raise ValueError(
                        f"zip[{i}][{j}]: keys {sorted(values)} differ from zip[{i}][0]'s {sorted(group[0])}; a group varies one set of keys"
                    )
                for key, value in values.items():
                    check_key(key, f"zip[{i}][{j}].{key}")
                    check_value(key, value, f"zip[{i}][{j}].{key}")
                check_dataset(values.get("task"), values.get("dataset"), f"zip[{i}][{j}].dataset")
        return v

    @field_validator("exclude")
    @classmethod
    def _exclude(cls, v: list[dict[str, Any]]) -> list[dict[str, Any]]:
        for i, rule in enumerate(v):
            check_match(rule, f"exclude[{i}]")
        return v

    @field_validator("seeds", mode="before")
    @classmethod
    def _seeds(cls, v: Any) -> Any:
        if isinstance(v, dict):  # adaptive: its errors name their key under seeds.
            try:
                adaptive = AdaptiveSeeds(**v)
            except ValidationError as exc:
                first = exc.errors()[0]
                loc = ".".join(str(p) for p in first["loc"])
                raise ValueError(f"seeds.{loc}: {first['msg'].removeprefix('Value error, ')}") from None
            if adaptive.max < adaptive.min:
                raise ValueError(f"seeds.max: {adaptive.max} is below seeds.min {adaptive.min}")
            return adaptive
        if isinstance(v, bool) or (isinstance(v, list) and any(isinstance(s, bool) for s in v)):  # YAML's yes / true
            raise ValueError(
                f"seeds: {v!r} is not a count; give a count >= 1, a non-empty list of seeds >= 0, or {{min, max, until_resolved}}"
            )
        if (isinstance(v, int) and v < 1) or (isinstance(v, list) and (not v or min(v) < 0)):
            raise ValueError("seeds: give a count >= 1, a non-empty list of seeds >= 0, or {min, max, until_resolved}")
        if (isinstance(v, int) and v > 2**63) or (isinstance(v, list) and all(isinstance(s, int) for s in v) and max(v) >= 2**63):
            raise ValueError("seeds: a seed is stored as a 64-bit integer; give seeds below 2**63")
        return v

    @model_validator(mode="after")
    def _adaptive_seeds(self) -> SweepSpec:
        """The ranking averages over every key it is not told about: each varied key must be the axis,
        a `within` key, the dataset, or a tunable hyperparameter (the selection takes the best over them)."""
        if not isinstance(self.seeds, AdaptiveSeeds):
            return self
        rule, where = self.seeds.until_resolved, "seeds.until_resolved"
        if self.search:  # a trial's value is told to Optuna once, over its seeds: more seeds later would not reach it
            raise ValueError(f"{where} and search: adaptive seeds do not combine with a search; give `seeds: N` or drop `search`")
        check_key(rule.axis, f"{where}.axis")
        if rule.axis not in self.axes:
            raise ValueError(f"{where}.axis: '{rule.axis}' is not a key this spec varies (it varies {', '.join(self.axes) or 'nothing'})")
        for i, key in enumerate(rule.within):
            check_key(key, f"{where}.within[{i}]")
            if key == rule.axis:
                raise ValueError(f"{where}.within[{i}]: '{key}' is the axis being ranked")
        from recipe.config import flagged

        others = [k for k in self.axes if k not in (rule.axis, "dataset", *rule.within, *flagged("tunable"))]
        if others:
            raise ValueError(
                f"{where}.within: the spec also varies {', '.join(others)}, which the ranking would average over; "
                "add them to `within` (or fix them)"
            )
        return self

    @model_validator(mode="after")
    def _rules_name_keys_a_run_has(self) -> SweepSpec:
        """A `when` or `exclude` key that neither `fixed`, the grid, a zip nor a conditional sets
        would match no run: the rule would silently apply nowhere."""
        given = set(self.fixed) | set(self.axes)
        rules = [(f"conditional[{i}].when", c.when) for i, c in enumerate(self.conditional)]
        rules += [(f"exclude[{i}]", rule) for i, rule in enumerate(self.exclude)]
        for where, rule in rules:
            for key in rule:
                if key not in given:
                    raise ValueError(f"{where}.{key}: no fixed setting or axis gives '{key}', so this rule would match no run")
        return self

    @model_validator(mode="after")
    def _fixed_dataset_of_fixed_task(self) -> SweepSpec:
        check_dataset(self.fixed.get("task"), self.fixed.get("dataset"), "fixed.dataset")
        return self

    def size_bound(self) -> int:
        """How many runs the spec expands to before exclusions (and the dedup of runs an unread
        setting makes equal), counted without listing them: only the keys a conditional's `when`
        reads are enumerated, every other axis is a factor (`seeds: 10**12` is refused at once)."""
        watched = {k for cond in self.conditional for k in cond.when}
        counts: Counter = Counter({tuple(sorted((k, v) for k, v in self.fixed.items() if k in watched)): 1})

        def spread(counts: Counter, grid: dict[str, list[Any]]) -> Counter:
            """Every combination times each of `grid`'s, projected on the watched keys."""
            factor = math.prod(len(v) for k, v in grid.items() if k not in watched)
            seen = {k: v for k, v in grid.items() if k in watched}
            out: Counter = Counter()
            for key, n in counts.items():
                for values in _product(seen) if seen else [{}]:
                    out[tuple(sorted({**dict(key), **values}.items()))] += n * factor
            return out

        counts = spread(counts, self.grid)
        for group in self.zip:
            out: Counter = Counter()
            for key, n in counts.items():
                for entry in group:
                    out[tuple(sorted({**dict(key), **{k: v for k, v in entry.items() if k in watched}}.items()))] += n
            counts = out
        for cond in self.conditional:
            hit = Counter({k: n for k, n in counts.items() if _matches(dict(k), cond.when)})
            counts = Counter({k: n for k, n in counts.items() if k not in hit}) + spread(hit, cond.grid)
        return sum(counts.values()) * self.seed_count

    @property
    def axes(self) -> list[str]:
        """The config keys this spec varies, in order of appearance."""
        keys = list(self.grid) + [k for c in self.conditional for k in c.grid] + [k for g in self.zip for d in g for k in d]
        return list(dict.fromkeys(keys))

    @property
    def seed_count(self) -> int:
        """How many seeds a cell may have (for adaptive seeds, `max`)."""
        if isinstance(self.seeds, AdaptiveSeeds):
            return self.seeds.max
        return self.seeds if isinstance(self.seeds, int) else len(self.seeds)

    @property
    def adaptive(self) -> bool:
        """Seeds added round by round until the ranking is resolved (analysis.adaptive)."""
        return isinstance(self.seeds, AdaptiveSeeds)

    @property
    def seed_list(self) -> list[int]:
        """The seeds a run may have: for adaptive seeds, up to `max` (analysis.adaptive says which now)."""
        if isinstance(self.seeds, AdaptiveSeeds):
            return list(range(self.seeds.max))
        return list(range(self.seeds)) if isinstance(self.seeds, int) else list(self.seeds)


class _UniqueKeyLoader(yaml.SafeLoader):
    """YAML whose mappings refuse a key given twice (PyYAML would keep the last one silently)."""


def _unique_mapping(loader: yaml.SafeLoader, node: yaml.MappingNode, deep: bool = False) -> dict:
    seen = set()
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        if key in seen:
            raise yaml.constructor.ConstructorError(None, None, f"key '{key}' is given twice", key_node.start_mark)
        seen.add(key)
    return loader.construct_mapping(node, deep=deep)


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _unique_mapping)


def load_spec(path: str | Path, max_runs: int = MAX_RUNS) -> SweepSpec:
    path = Path(path)
    try:
        raw = yaml.load(path.read_text(), Loader=_UniqueKeyLoader)  # noqa: S506 - a SafeLoader
    except FileNotFoundError:
        raise SpecError(f"{path}: no such spec file") from None
    except IsADirectoryError:
        raise SpecError(f"{path}: is a folder; give a spec file (e.g. {path}/<name>.yaml)") from None
    except UnicodeDecodeError as exc:
        raise SpecError(f"{path}: not UTF-8 text (byte {exc.start}); save the spec as UTF-8") from None
    except yaml.YAMLError as exc:
        raise SpecError(f"{path}: not valid YAML: {exc}") from None
    if not isinstance(raw, dict):
        raise SpecError(f"{path}: a spec is a mapping with at least `name`")
    if (size := expanded_size(raw)) > MAX_VALUES:
        raise SpecError(f"{path}: expands to {size:.3g} values through YAML aliases, more than {MAX_VALUES:,}; write the values out")
    unknown = [k for k in raw if k not in SweepSpec.model_fields]
    if unknown:
        close = difflib.get_close_matches(unknown[0], list(SweepSpec.model_fields), n=1)
        hint = f" (did you mean '{close[0]}'?)" if close else ""
        raise SpecError(f"{path}: unknown key '{unknown[0]}'{hint}; allowed: {', '.join(SweepSpec.model_fields)}")
    try:
        spec = SweepSpec(**raw)
    except ValidationError as exc:
        first = exc.errors()[0]
        loc = ".".join(str(p) for p in first["loc"])
        msg = first["msg"].removeprefix("Value error, ")
        raise SpecError(f"{path}: {loc + ': ' if loc and not msg.startswith(loc.split('.')[0]) else ''}{msg}") from None
    spec._path = str(path)
    if not spec.search and spec.size_bound() > max_runs:
        raise too_many_runs(path, spec.size_bound(), max_runs)
    return spec


def _matches(combo: dict[str, Any], rule: dict[str, Any]) -> bool:
    return all(combo.get(k) in (v if isinstance(v, list) else [v]) for k, v in rule.items())


def _product(grid: dict[str, list[Any]]) -> list[dict[str, Any]]:
    keys = list(grid)
    return [dict(zip(keys, values, strict=True)) for values in itertools.product(*(grid[k] for k in keys))]
