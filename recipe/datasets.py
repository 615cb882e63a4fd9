"""How a dataset name is read, whatever task it is for: a published OG-MARL name (resolved in the
cache), one of our dataset folders, a vault's quality folder; what a folder's header says without
reading its arrays; and how an exported tier scores as the tier it came from."""

from __future__ import annotations

import os
import socket
from pathlib import Path
from typing import TYPE_CHECKING

from recipe.data.episode_ends import TimeLimitEnds
from recipe.data.steps import cached
from recipe.data.store import files_version, is_dataset, load_meta, meta_sizes, open_dataset
from recipe.data.vault import in_vault, read_vault, vault_header

if TYPE_CHECKING:  # torch: imported when a run reads a dataset
    from recipe.data.offline import OfflineData


def _folder(name: str) -> Path:
    """A published name's cache folder (it must be there), or the path itself."""
    published = _published(name)
    if published is None:
        return Path(name)
    download_name, folder = published
    if not folder.is_dir():
        raise FileNotFoundError(f"dataset: {folder} is not in the cache; run `recipe data download {download_name}`")
    return folder


def _family(path: Path) -> str | None:
    """`<source>/<env>` of a vault quality folder at `.../<source>/<env>/<scenario>.vlt/<quality>`."""
    parts = path.absolute().parts
    return "/".join(parts[-4:-2]) if len(parts) >= 4 and parts[-2].endswith(".vlt") else None


def _header(name: str) -> dict:
    """Sizes, recorded layout and family of a dataset, reading no arrays (empty if it is not there)."""
    published = _published(name)
    if published is not None:
        from recipe.data.download import DATASETS

        ds = DATASETS[published[0]]
        header = {"family": f"{ds.source}/{ds.env}"}
        if published[1].is_dir():
            header.update(vault_header(published[1]))
        return header
    path = Path(name)
    if is_dataset(path):
        meta = load_meta(path)
        return {**meta_sizes(meta), **{k: meta[k] for k in ("layout",) if k in meta}}
    if in_vault(path) and path.is_dir():
        return {"family": _family(path), **vault_header(path)}
    return {}


def _read(task: str, name: str, time_limit: TimeLimitEnds | None) -> OfflineData:
    """A dataset folder or vault quality, read once per process while its files stay the same."""
    folder = _folder(name)
    if is_dataset(folder):
        return open_dataset(folder)
    if in_vault(folder):
        from recipe.data.offline import OfflineData

        key = ("vault", str(folder.resolve()), time_limit)
        data = cached(key, files_version(folder), lambda: OfflineData.from_steps(*read_vault(folder, time_limit=time_limit)))
        return _as_tier(task, data)
    if not folder.exists():
        raise FileNotFoundError(f"dataset {name}: no such folder on {socket.gethostname()}")
    raise ValueError(f"dataset: {name} on {socket.gethostname()} is neither a dataset folder of ours nor a vault's quality folder")


def _published_qualities(name: str) -> tuple[str, ...]:
    """The qualities of the published dataset `name` names (its `<source>/<env>/<scenario>`), if any."""
    from recipe.data.download import DATASETS

    key = str(name).rpartition("/")[0]
    return tuple(DATASETS[key].qualities) if key in DATASETS else ()


def _is_path(name: str) -> bool:
    """A dataset name written as a path (a folder, relative or absolute), not a quality's name."""
    return "/" in name or os.sep in name or name.startswith((".", "~"))


def _as_tier(task: str, data: OfflineData) -> OfflineData:
    """A vault exported from one of this task's built tiers (`recipe data export`: its metadata names
    the task and tier version, and its checksum is the one its steps have) scores as the tier does."""
    from recipe.data.meta import tier_version, tiers_of

    meta, ref = data.metadata, tiers_of(task).get("reference")
    ours = meta.get("task") == task and meta.get("checksum") == data.checksum
    if ours and str(meta.get("dataset_version")) == str(tier_version(task)) and ref is not None:
        return _scored_as_tier(task, data, (ref["min"], ref["max"]))
    return data


def _scored_as_tier(task: str, data: OfflineData, ref: tuple[float, float] | None) -> OfflineData:
    """`data` scored against the task's built tiers' reference (the paper's rule over them), under
    the key of their version, `<task>@recipe[-v<version>]`."""
    from recipe.data.meta import reference_key
    from recipe.references import register_reference

    if ref is not None:
        key = reference_key(task)
        register_reference(key, *ref, source="marl-recipe built tiers (medium_replay min, expert max)")
        data.metadata["reference_key"] = key
    return data


def _published(name: str) -> tuple[str, Path] | None:
    """`<source>/<env>/<scenario>/<Quality>` of OG-MARL's table -> (download name, its vault quality folder in the cache)."""
    from recipe.data.download import DATASETS, vault_path
    from recipe.data.meta import cache_dir

    key, _, quality = str(name).rpartition("/")
    if key not in DATASETS or quality not in DATASETS[key].qualities:
        return None
    return key, vault_path(key, cache_dir() / "og-marl") / quality


def _quality(task: str, name: str) -> str:
    prefix = f"{task}/"
    return name[len(prefix) :] if name.startswith(prefix) else name
