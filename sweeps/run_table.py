"""A study's runs as columns (run id, the fields its state and staleness read, each axis's value)
and their cache on disk: `sweep status`, `plan` and the resume of a finished store read one file
instead of expanding the spec, and status and that resume import neither torch nor the run config.

The cache is keyed by the spec's text and by everything else that decides its runs: the code of
recipe/ and sweeps/ (and of the option modules named in $RECIPE_OPTIONS), and the versions of
pydantic, PyYAML and Python. A process that had the run config loaded before it asked (a test's
monkeypatch, a notebook's edit), or that registered an option from code outside those, neither
reads nor writes it. Grids only: a search's and adaptive seeds' runs depend on the store.
$RECIPE_PLAN_CACHE names the folder (default ~/.cache/marl-recipe/plans; `off`: none).
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import os
import sys
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.feather as feather

FORMAT = 1
KEEP = 16  # cached plans kept, newest first (one per spec text and code version)
# the fields a run's state and staleness read (sweeps.plan), beside its id and its axes' values
FIELDS = {"num_updates": pa.int64(), "task": pa.string(), "dataset": pa.string(), "dataset_size": pa.int64(), "mode": pa.string()}
_CODE = ("recipe", "sweeps")  # the packages whose code expands a spec


@dataclass
class RunTable:
    """The runs of a study, one row each in expansion order, with `keys` (its axes, a search's
    params, the seed) as strings ("-" where a run does not read the key). `configs` are the
    RunConfigs where the table was built from them; `spec_path` expands them otherwise."""

    table: pa.Table
    keys: list[str]
    configs: list | None = None
    spec_path: str | None = None
    _ids: list[str] | None = field(default=None, repr=False)
    _spec: object = field(default=None, repr=False)  # the SweepSpec, once read from spec_path

    @classmethod
    def of(cls, configs, keys: list[str] = (), keep: bool = True, spec_path: str | None = None) -> RunTable:
        """The table of these RunConfigs (an iterable: with `keep` false, none is held past its row)."""
        from recipe.config import active_values

        keys, kept = list(keys), []
        ids, fields = [], {name: [] for name in FIELDS}
        codes, seen = [[] for _ in keys], [{} for _ in keys]  # per key: each run's code, and code by value
        for c in configs:
            ids.append(c.run_id())
            for name, column in fields.items():
                column.append(getattr(c, name))
            for column, known, value in zip(codes, seen, active_values(c, keys, "-"), strict=True):
                column.append(known.setdefault((type(value), value), len(known)))  # a million runs hold small ints
            if keep:
                kept.append(c)
        columns = {"run_id": pa.array(ids, pa.string())}
        columns |= {name: pa.array(fields[name], kind) for name, kind in FIELDS.items()}
        for k, column, known in zip(keys, codes, seen, strict=True):
            position: dict[str, int] = {}  # values alike as text are one (1 and "1")
            remap = np.array([position.setdefault(str(value), len(position)) for _, value in known], np.int32)
            indices = remap[np.array(column, np.int64)] if column else np.zeros(0, np.int32)
            columns[f"key:{k}"] = pa.DictionaryArray.from_arrays(pa.array(indices), pa.array(list(position), pa.string()))
        return cls(pa.table(columns), keys, configs=kept if keep else None, spec_path=spec_path)

    def __len__(self) -> int:
        return self.table.num_rows

    def __iter__(self):
        """The runs' RunConfigs (expanded from spec_path, once, where the table does not hold them)."""
        if self.configs is None:
            self.configs = self.configs_of(set(self.ids))
        return iter(self.configs)

    @property
    def ids(self) -> list[str]:
        if self._ids is None:
            self._ids = self.table.column("run_id").to_pylist()
        return self._ids

    def column(self, name: str) -> list:
        return self.table.column(name).to_pylist()

    def counts(self, key: str, where: np.ndarray | None = None) -> dict[str, int]:
        """How many runs take each value of `key` (of those `where` is true), in the order values first appear."""
        values = self.table.column(f"key:{key}").combine_chunks()
        if not pa.types.is_dictionary(values.type):
            values = values.dictionary_encode()
        codes = values.indices.to_numpy(zero_copy_only=False)
        counts = np.bincount(codes[where] if where is not None else codes, minlength=len(values.dictionary))
        present, first = np.unique(codes, return_index=True)
        names = values.dictionary.to_pylist()
        return {names[c]: int(counts[c]) for c in present[np.argsort(first)]}  # in the order values first appear

    def sweep_spec(self, spec):
        """The SweepSpec itself where `spec` is a cached plan's PlannedSpec."""
        return self._read_spec() if isinstance(spec, PlannedSpec) else spec

    def configs_of(self, wanted: set[str]) -> list:
        """The RunConfigs of the runs in `wanted`, in the table's order (expanding the spec if it must)."""
        if self.configs is not None:
            return [c for c in self.configs if c.run_id() in wanted]
        if not wanted:
            return []
        from sweeps.expand import iter_runs

        return list(iter_runs(self._read_spec(), wanted))

    def _read_spec(self):
        if self._spec is None:  # read once: a resume asks for both the spec and its runs
            from sweeps.spec import load_spec

            self._spec = load_spec(self.spec_path, max_runs=sys.maxsize)  # the cached plan checked the bound
        return self._spec


def folder() -> Path | None:
    where = os.environ.get("RECIPE_PLAN_CACHE", "")
    if where.lower() in ("off", "0", "false", "no"):
        return None
    return Path(where) if where else Path.home() / ".cache" / "marl-recipe" / "plans"


def cache_key(spec_path: str, trusted: bool = True) -> str | None:
    """The key of this spec's text under this code, or None where no cached plan can be trusted
    (`trusted` false: the process had the expansion's code loaded before it asked, and may have
    changed it)."""
    if folder() is None or not trusted:
        return None
    try:
        text = Path(spec_path).read_bytes()
    except OSError:
        return None  # load_spec says why
    from recipe.options import ALL, plugin_modules

    digest, files = hashlib.sha256(b"%d\0" % FORMAT + text), set()
    for package in _CODE:
        root = Path(__file__).resolve().parent.parent / package
        for file in sorted(root.rglob("*")):
            if file.suffix in (".py", ".json", ".yaml") and file.is_file():
                files.add(file)
                digest.update(str(file.relative_to(root)).encode() + b"\0" + file.read_bytes())
    for module in plugin_modules():
        try:
            origin = Path(importlib.util.find_spec(module).origin).resolve()
        except (ImportError, AttributeError, TypeError, ValueError):
            return None  # the expansion imports it and says why
        files.add(origin)
        digest.update(module.encode() + b"\0" + origin.read_bytes())
    # An option registered in this process from elsewhere (a test's toy, a notebook's) is code the
    # key does not cover: no cache then.
    for registry in ALL.values():
        for option in registry._options.values():
            source = getattr(sys.modules.get(option.__module__), "__file__", None)
            if source is None or Path(source).resolve() not in files:
                return None
    versions = [sys.version, *(metadata.version(p) for p in ("pydantic", "pyyaml"))]
    digest.update("\0".join(versions).encode())
    return digest.hexdigest()[:32]


@dataclass(frozen=True)
class PlannedSpec:
    """What status, plan and a resume with nothing to run read of a grid spec, from its cached plan."""

    name: str
    axes: list[str]
    size_bound: int
    unread: dict[str, str]
    search: None = None
    adaptive: bool = False


def read(key: str | None, spec_path: str, max_runs: int) -> tuple[PlannedSpec, RunTable] | None:
    """A grid spec's cached plan (its bound checked against `max_runs`), or None."""
    from sweeps import too_many_runs

    if key is None:
        return None
    try:
        table = feather.read_table(folder() / f"{key}.arrow", memory_map=False)
        meta = json.loads(table.schema.metadata[b"recipe.plan"])
    except (OSError, KeyError, TypeError, ValueError, pa.ArrowInvalid):
        return None  # not there, or cut short: expanded again and written anew
    spec = PlannedSpec(meta["name"], meta["axes"], meta["size_bound"], meta["unread"])
    if spec.size_bound > max_runs:
        raise too_many_runs(spec_path, spec.size_bound, max_runs)
    return spec, RunTable(table.replace_schema_metadata(None), meta["keys"], spec_path=spec_path)


def write(key: str | None, spec, runs: RunTable, unread: dict[str, str]) -> None:
    """Keep a grid's plan (best effort: a cache that cannot be written costs the next command its expansion)."""
    if key is None:
        return
    where = folder()
    meta = {"name": spec.name, "axes": list(spec.axes), "size_bound": spec.size_bound(), "unread": unread, "keys": runs.keys}
    table = runs.table.replace_schema_metadata({"recipe.plan": json.dumps(meta)})
    try:
        where.mkdir(parents=True, exist_ok=True)
        tmp = where / f".{key}.{os.getpid()}.tmp"
        feather.write_feather(table, tmp, compression="zstd")
        os.replace(tmp, where / f"{key}.arrow")  # atomic: a reader sees the whole plan or none
        for old in sorted(where.glob("*.arrow"), key=lambda p: p.stat().st_mtime, reverse=True)[KEEP:]:
            old.unlink(missing_ok=True)
    except OSError:
        pass
