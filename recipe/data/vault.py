"""Read OG-MARL datasets stored as flashbax Vaults, without JAX or flashbax.

A Vault quality folder `.../<scenario>.vlt/<quality>/` holds `metadata.json` and one tensorstore
OCDBT key-value store. Every leaf of the recorded experience is a zarr v2 array in that store,
named by its dotted path with a trailing dot (`observations.`, `infos.state.`, ...), declared
(B, 10**13, ...) and valid only on [:, :vault_index], where `vault_index` is an int32 array of
shape [1] in the same store (flashbax's vault.py; OG-MARL's vault_utils read the same layout).

`read_vault` returns the step dict of recipe.data.offline (`OfflineData.from_steps(steps, meta)`):

- Episodes are concatenated along T. A step ends its episode when *any* agent's terminal (or
  truncation) flag is set there: OG-MARL's writers set them for all agents at once; `any` also
  ends an episode where they disagree, and `metadata["mixed_end_steps"]` counts such steps.
  A step flagged both terminal and truncated counts as terminated (no bootstrap).
- B > 1 (OMAR's conversions, B = 5): the B rows are laid end to end along T. The last step of
  every row is made to end an episode: if the Vault left it unfinished it is marked truncated,
  so nothing bootstraps across rows and the cut episode is not taken for a terminal one.
- state is `infos.state`; without it, the agents' observations concatenated ([T, N * O]).
- Discrete actions (int indices) become one-hot over A = the number of `infos.legals` columns;
  continuous actions are kept as they are, with legal all True. A recorded discrete action that
  its legal mask forbids is made legal (counted in `metadata["legal_repaired"]`, with a warning).
- A per-step `infos.mask` (zero-padding of sequences converted from OG-MARL's tfrecords) drops
  the steps it marks 0.

Episode statistics (return = mean over agents of their summed rewards; length in steps) are over
the episodes the Vault itself ended; the pieces cut by a row end are counted separately.

Time-limit ends stored as terminals (OMIGA's data; `TimeLimitEnds`, given by the layout the
dataset was recorded in, recipe/tasks.py) are read as truncations, so they bootstrap. The rule
applies only where the Vault's truncations are all zero (a Vault that records truncations is
trusted). Such data may end every episode with one extra final-observation row, the row that
carries the terminal flag (OMIGA's own loader never starts a transition on a done row):
- with final-observation rows, an episode flagged after L + 1 rows (L = the episode limit) ran
  into the time limit. The extra row is dropped from every episode, and the step before it ends
  the episode: truncated after L steps, terminated before. A truncated step has no stored next
  observation, so the last of a time-limit episode's L steps is never sampled (1 in L);
- without them, an episode flagged after exactly L rows ends truncated, shorter ones terminated.
Which of the two the data holds is read off the episode lengths: the longest flagged episode
has L + 1 rows, or L. Where no episode reaches the limit, `TimeLimitEnds.final_observation_rows`
says; episodes longer than L + 1 rows leave the flags as they are. `metadata["time_limit_rule"]`
says what was decided and how.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from recipe.data.episode_ends import TimeLimitEnds, ends_summary, episode_flags
from recipe.data.steps import episode_stats

METADATA_FILE = "metadata.json"
INDEX_ARRAY = "vault_index"
REQUIRED = ("observations", "actions", "rewards", "terminals")
OPTIONAL = ("truncations", "infos.state", "infos.legals", "infos.mask")

__all__ = ["TimeLimitEnds", "read_vault", "write_vault", "list_qualities", "vault_header", "vault_info", "episode_stats"]


def _tensorstore():
    try:
        import tensorstore
    except ImportError as error:
        raise ImportError("reading OG-MARL Vaults needs tensorstore: pip install -e '.[vault]'") from error
    return tensorstore


# --- locating a quality folder ----------------------------------------------------------------


def in_vault(path: str | os.PathLike) -> bool:
    """Whether a path names a vault (`<scenario>.vlt`) or something inside one."""
    return any(part.endswith(".vlt") for part in Path(path).parts)


def _is_vault_dir(path: Path) -> bool:
    return path.name.endswith(".vlt")


def list_qualities(vault_dir: str | os.PathLike) -> list[str]:
    """The quality folders of a `<scenario>.vlt` folder: its sub-folders holding a metadata.json,
    sorted (names are case- and hyphen-sensitive)."""
    vault_dir = Path(vault_dir).expanduser()
    if not _is_vault_dir(vault_dir):
        raise ValueError(f"{vault_dir} is not a Vault folder (its name should end in '.vlt')")
    if not vault_dir.is_dir():
        raise FileNotFoundError(f"Vault folder {vault_dir} does not exist")
    return sorted(p.name for p in vault_dir.iterdir() if not p.name.startswith(".") and (p / METADATA_FILE).is_file())


def _not_in_vault(path: Path) -> ValueError:
    if any(_is_vault_dir(p) for p in path.parents):
        return ValueError(f"{path} is not a quality folder: expected <scenario>.vlt/<quality>, directly inside the '.vlt' folder")
    found = sorted(p.name for p in path.iterdir() if p.is_dir() and _is_vault_dir(p)) if path.is_dir() else []
    hint = f"; Vaults found in it: {', '.join(found)}" if found else ""
    return ValueError(f"{path} is not inside a Vault folder: expected <scenario>.vlt/<quality>, a folder ending in '.vlt'{hint}")


def _missing_quality(path: Path) -> FileNotFoundError:
    qualities = list_qualities(path.parent)

    def plain(name: str) -> str:
        return name.lower().replace("-", "").replace("_", "")

    close = [q for q in qualities if plain(q) == plain(path.name)]
    hint = f" (did you mean '{close[0]}'? names are case- and hyphen-sensitive)" if close else ""
    listed = ", ".join(qualities) or "(none)"
    return FileNotFoundError(f"quality '{path.name}' not found in {path.parent}{hint}; qualities there: {listed}")


def _quality_dir(path: str | os.PathLike) -> Path:
    """Check that `path` is `<...>/<scenario>.vlt/<quality>` and that it exists."""
    path = Path(path).expanduser().absolute()
    if _is_vault_dir(path):
        if not path.is_dir():
            raise FileNotFoundError(f"Vault folder {path} does not exist")
        listed = ", ".join(list_qualities(path)) or "(none found)"
        raise ValueError(f"{path} is a Vault folder; give one of its qualities, {path}/<quality>, with quality one of: {listed}")
    if not _is_vault_dir(path.parent):
        raise _not_in_vault(path)
    if not path.parent.is_dir():
        raise FileNotFoundError(f"Vault folder {path.parent} does not exist (looking for quality '{path.name}')")
    if not path.is_dir():
        raise _missing_quality(path)
    return path


def _leaf_names(structure: dict, prefix: str = "") -> dict[str, str]:
    """{'infos.state': 'infos.state.', ...}: the dotted path of each leaf and its array name."""
    names = {}
    for key, value in structure.items():
        if isinstance(value, dict):
            names.update(_leaf_names(value, f"{prefix}{key}."))
        else:
            names[f"{prefix}{key}"] = f"{prefix}{key}."
    return names


class _Vault:
    """An opened quality folder: its metadata, its leaves' stores and the valid length."""

    def __init__(self, path: str | os.PathLike):
        self.path = _quality_dir(path)
        meta_path = self.path / METADATA_FILE
        if not meta_path.is_file():
            raise FileNotFoundError(f"quality folder {self.path} has no {METADATA_FILE}; is it a flashbax Vault?")
        try:
            self.metadata = json.loads(meta_path.read_text())
        except json.JSONDecodeError as error:
            raise ValueError(f"{meta_path} is not valid JSON: {error}") from error
        version = self.metadata.get("version")
        if not isinstance(version, (int, float)) or int(version) != 1:
            raise ValueError(f"{meta_path}: Vault format version {version!r} is not supported (this reader knows 1.x)")
        self.version = float(version)
        structure = self.metadata.get("structure_shape")
        if not isinstance(structure, dict):
            raise ValueError(f"{meta_path} has no 'structure_shape' describing the Vault's leaves")
        self.names = _leaf_names(structure)
        for key in REQUIRED:
            if key not in self.names:
                raise ValueError(f"Vault {self.path} has no '{key}.' leaf (its metadata.json lists: {', '.join(sorted(self.names))})")
        if not (self.path / "manifest.ocdbt").is_file():
            raise FileNotFoundError(f"quality folder {self.path} has no OCDBT store (manifest.ocdbt missing)")
        self._ts = _tensorstore()
        self._context = self._ts.Context()
        self._stores: dict[str, Any] = {}
        index = self._open(INDEX_ARRAY, INDEX_ARRAY).read().result()
        self.length = int(np.asarray(index).reshape(-1)[0])
        if self.length <= 0:
            raise ValueError(f"Vault {self.path} is empty (vault_index = {self.length})")
        first = self.store("observations")
        self.rows = int(first.shape[0])
        if first.shape[1] < self.length:
            raise ValueError(f"Vault {self.path}: vault_index {self.length} exceeds the 'observations.' array's time axis {first.shape[1]}")

    def _spec(self, name: str) -> dict:
        return {"driver": "zarr", "kvstore": {"driver": "ocdbt", "base": f"file://{self.path}", "path": name}}

    def _open(self, key: str, name: str):
        try:
            return self._ts.open(self._spec(name), read=True, context=self._context).result()
        except ValueError as error:
            if "NOT_FOUND" in str(error):
                raise ValueError(f"Vault {self.path} has no '{name}' array in its store (metadata.json lists leaf '{key}')") from error
            raise ValueError(f"cannot open leaf '{name}' of Vault {self.path}: {error}") from error

    def has(self, key: str) -> bool:
        return key in self.names

    def store(self, key: str):
        if key not in self._stores:
            self._stores[key] = self._open(key, self.names[key])
        return self._stores[key]

    def shape(self, key: str) -> tuple[int, ...]:
        """The leaf's shape over the valid steps: (B, vault_index, ...)."""
        shape = tuple(int(d) for d in self.store(key).shape)
        return (shape[0], self.length, *shape[2:])

    def dtype(self, key: str) -> np.dtype:
        return np.dtype(self.store(key).dtype.numpy_dtype)

    def read(self, *keys: str) -> dict[str, np.ndarray]:
        """Whole leaves [:, :vault_index], read concurrently."""
        for key in keys:
            if self.shape(key)[0] != self.rows:
                rows = self.shape(key)[0]
                raise ValueError(f"Vault {self.path}: leaf '{self.names[key]}' has {rows} batch rows, 'observations.' has {self.rows}")
        futures = {key: self.store(key)[:, : self.length].read() for key in keys}
        out = {}
        for key, future in futures.items():
            try:
                out[key] = np.asarray(future.result())
            except Exception as exc:  # tensorstore raises ValueError or its own errors for damaged chunks
                raise ValueError(
                    f"Vault {self.path}: leaf '{self.names[key]}' cannot be read ({str(exc).splitlines()[0][:200]}); "
                    f"the vault is damaged: remove {self.path.parent} and download it again"
                ) from None
        return out


# --- actions ----------------------------------------------------------------------------------


def _is_discrete(vault: _Vault) -> bool:
    return np.issubdtype(vault.dtype("actions"), np.integer) or vault.has("infos.legals")


def _indices(vault: _Vault, index: np.ndarray) -> np.ndarray:
    if not np.issubdtype(index.dtype, np.integer) and np.any(index != np.round(index)):
        raise ValueError(f"Vault {vault.path}: discrete 'actions.' hold non-integer values")
    return index.astype(np.int64)


def _actions(vault: _Vault, raw: np.ndarray, legals: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, int]:
    """actions [T, N, A] float32, legal [T, N, A] bool, and how many legal entries were repaired."""
    t, n = raw.shape[:2]
    if not _is_discrete(vault):
        actions = raw.astype(np.float32, copy=False)
        if actions.ndim == 2:
            actions = actions[..., None]
        if actions.ndim != 3:
            raise ValueError(f"Vault {vault.path}: 'actions.' has shape {vault.shape('actions')}, expected (B, T, N, A) or (B, T, N)")
        return actions, np.ones(actions.shape, bool), 0
    if legals is not None and raw.ndim == 3 and raw.shape[-1] > 1:  # stored one-hot already
        if np.any((raw != 0) & (raw != 1)) or np.any(raw.sum(-1) != 1):
            raise ValueError(f"Vault {vault.path}: 'actions.' {vault.shape('actions')} with legal masks are neither indices nor one-hot")
        return raw.astype(np.float32, copy=False), legals.reshape(raw.shape) != 0, 0
    index = _indices(vault, raw.reshape(t, n))
    if legals is not None:
        legal = legals.reshape(t, n, -1) != 0
        size = legal.shape[-1]
    else:
        size = int(index.max()) + 1
        legal = np.ones((t, n, size), bool)
    bad = (index < 0) | (index >= size)
    if bad.any():
        count = int(bad.sum())
        raise ValueError(f"Vault {vault.path}: {count} discrete actions lie outside [0, {size}) (the number of legal-action columns)")
    actions = np.zeros((t, n, size), np.float32)
    np.put_along_axis(actions, index[..., None], 1.0, axis=-1)
    taken = np.take_along_axis(legal, index[..., None], axis=-1)[..., 0]
    repaired = int((~taken).sum())
    if repaired:
        warnings.warn(f"Vault {vault.path}: {repaired} agent-steps took an action their legal mask forbids; marked legal", stacklevel=3)
        np.put_along_axis(legal, index[..., None], True, axis=-1)
    return actions, legal, repaired


# --- public API ---------------------------------------------------------------------------------


RECORDED_KEYS = ("task", "layout", "dataset_version", "checksum")  # what our writers record of where the data came from


def _describe(vault: _Vault) -> dict[str, Any]:
    return {
        "source": str(vault.path),
        "scenario": vault.path.parent.name[: -len(".vlt")],
        "quality": vault.path.name,
        "vault_version": vault.version,
        "batch_rows": vault.rows,
        **{k: vault.metadata[k] for k in RECORDED_KEYS if k in vault.metadata},
    }


def read_vault(path: str | os.PathLike, time_limit: TimeLimitEnds | None = None) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """The steps of one Vault quality folder (`.../<scenario>.vlt/<quality>`) and its metadata,
    ready for `OfflineData.from_steps(steps, metadata)`. See the module docstring for the rules;
    `time_limit`: the family stores time-limit ends as terminals."""
    vault = _Vault(path)
    keys = [k for k in (*REQUIRED, *OPTIONAL) if vault.has(k)]
    leaves = vault.read(*keys)
    rows, length = vault.rows, vault.length
    flags = episode_flags(leaves, rows, length, time_limit)
    keep = flags["keep"]

    def steps_of(key: str) -> np.ndarray:
        array = leaves.pop(key)
        array = array.reshape(rows * length, *array.shape[2:])
        return array if keep.all() else array[keep]

    obs = steps_of("observations").astype(np.float32, copy=False)
    if obs.ndim != 3:
        raise ValueError(f"Vault {vault.path}: 'observations.' has shape {vault.shape('observations')}, expected (B, T, N, O)")
    t, n = obs.shape[:2]
    rewards = steps_of("rewards").astype(np.float32, copy=False).reshape(t, -1)
    if rewards.shape[1] != n:
        raise ValueError(f"Vault {vault.path}: 'rewards.' has shape {vault.shape('rewards')}, expected (B, T, {n})")
    if vault.has("infos.state"):
        state = steps_of("infos.state").astype(np.float32, copy=False).reshape(t, -1)
        state_source = "infos.state"
    else:
        state = obs.reshape(t, -1)
        state_source = "observations (concatenated over agents)"
    legals = steps_of("infos.legals") if vault.has("infos.legals") else None
    actions, legal, repaired = _actions(vault, steps_of("actions"), legals)
    steps = {
        "obs": obs,
        "state": state,
        "actions": actions,
        "legal": legal,
        "rewards": rewards,
        "terminated": flags["terminated"],
        "truncated": flags["truncated"],
    }
    metadata = {
        **_describe(vault),
        **ends_summary(rewards, flags),
        "discrete": _is_discrete(vault),
        "state_source": state_source,
        "legal_repaired": repaired,
    }
    return steps, metadata


def _sizes(vault: _Vault, leaves: dict[str, np.ndarray]) -> dict[str, Any]:
    obs_shape = vault.shape("observations")
    agents, obs_dim = obs_shape[2], obs_shape[3] if len(obs_shape) > 3 else 1
    discrete = _is_discrete(vault)
    if discrete:
        action_dim = vault.shape("infos.legals")[-1] if vault.has("infos.legals") else int(leaves["actions"].max()) + 1
    else:
        action_shape = vault.shape("actions")
        action_dim = action_shape[3] if len(action_shape) > 3 else 1
    state_dim = int(np.prod(vault.shape("infos.state")[2:])) if vault.has("infos.state") else agents * obs_dim
    return {"agents": agents, "obs_dim": obs_dim, "action_dim": action_dim, "state_dim": state_dim, "discrete": discrete}


def _size_leaves(vault: _Vault) -> list[str]:
    """What must be read to know the sizes: a discrete Vault without legal masks, its actions."""
    return ["actions"] if _is_discrete(vault) and not vault.has("infos.legals") else []


def vault_header(path: str | os.PathLike) -> dict[str, Any]:
    """Where a Vault quality folder is and its sizes (agents, obs_dim, action_dim, state_dim,
    discrete), from its metadata: no arrays are read but a discrete Vault's actions without legal masks."""
    vault = _Vault(path)
    return {**_describe(vault), **_sizes(vault, vault.read(*_size_leaves(vault)))}


def vault_info(path: str | os.PathLike, time_limit: TimeLimitEnds | None = None) -> dict[str, Any]:
    """Sizes and episode statistics of a Vault quality folder, reading only its rewards and flags
    (and its actions when a discrete Vault has no legal masks)."""
    vault = _Vault(path)
    keys = [k for k in ("rewards", "terminals", "truncations", "infos.mask") if vault.has(k)] + _size_leaves(vault)
    leaves = vault.read(*keys)
    flags = episode_flags(leaves, vault.rows, vault.length, time_limit)
    rewards = leaves["rewards"].reshape(vault.rows * vault.length, -1)[flags["keep"]]
    return {**_describe(vault), **_sizes(vault, leaves), "leaves": sorted(vault.names), **ends_summary(rewards, flags)}


CAPACITY = 10**13  # flashbax's declared time axis


def write_vault(
    quality: str | os.PathLike,
    leaves: dict[str, np.ndarray],
    length: int | None = None,
    *,
    version: float = 1.2,
    chunk_t: int | None = None,
    **metadata: Any,
) -> Path:
    """Write a Vault quality folder in flashbax's layout (what `read_vault` reads): `leaves` maps
    dotted leaf names ('observations', 'infos.state', ...) to arrays (B, T, ...), valid on
    [:, :length] (default T), each a gzip zarr array chunked along T (`chunk_t`, default zarr's);
    extra `metadata` (e.g. task=, layout=) goes into metadata.json. Written into a hidden folder
    beside it and renamed, so a crash leaves no half Vault."""
    ts = _tensorstore()
    quality = Path(quality).expanduser().absolute()
    if quality.exists():
        raise FileExistsError(f"{quality} exists; remove it first")
    quality.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=quality.parent, prefix=f".{quality.name}."))
    try:
        shapes: dict = {}
        dtypes: dict = {}
        for key, array in leaves.items():
            *parents, last = key.split(".")
            node_s, node_d = shapes, dtypes
            for p in parents:
                node_s, node_d = node_s.setdefault(p, {}), node_d.setdefault(p, {})
            node_s[last] = str((array.shape[0], array.shape[1], *array.shape[2:]))
            node_d[last] = array.dtype.name
        meta = {"version": version, "structure_shape": shapes, "structure_dtype": dtypes, **metadata}
        (tmp / METADATA_FILE).write_text(json.dumps(meta))
        context, base = ts.Context(), f"file://{tmp}"
        for key, array in leaves.items():
            spec = {"driver": "zarr", "kvstore": {"driver": "ocdbt", "base": base, "path": f"{key}."}}
            spec["metadata"] = {"compressor": {"id": "gzip", "level": 5}}
            if chunk_t:
                spec["metadata"]["chunks"] = [array.shape[0], int(chunk_t), *array.shape[2:]]
            store = ts.open(spec, create=True, shape=(array.shape[0], CAPACITY, *array.shape[2:]), dtype=array.dtype.name, context=context)
            store.result()[:, : array.shape[1]].write(array).result()  # one large write per leaf
        index_spec = {"driver": "zarr", "kvstore": {"driver": "ocdbt", "base": base, "path": INDEX_ARRAY}, "metadata": {}}
        index = ts.open(index_spec, create=True, shape=(1,), dtype="int32", context=context).result()
        steps = next(iter(leaves.values())).shape[1]
        index.write(np.array([steps if length is None else length], np.int32)).result()
        del context, index
        os.replace(tmp, quality)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return quality
