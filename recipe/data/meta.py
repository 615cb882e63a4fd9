"""What a dataset is without reading its arrays: the tiers a task declares (tiers.json beside its
behaviour policies), where the cache keeps a build, and a dataset folder's meta.json. Torch-free:
a sweep's status reads these to tell stale runs."""

from __future__ import annotations

import json
import os
from pathlib import Path

POLICY_ROOT = Path(__file__).parent / "policies"


def cache_dir() -> Path:
    return Path(os.environ.get("RECIPE_DATA_DIR", Path.home() / ".cache" / "marl-recipe" / "datasets"))


def policy_folder(task: str) -> Path:
    """Where a task's behaviour policies and tiers.json live (POLICY_ROOT read at the call: tests point it elsewhere)."""
    return POLICY_ROOT / task


def tiers_of(task: str) -> dict:
    file = policy_folder(task) / "tiers.json"
    return json.loads(file.read_text()) if file.is_file() else {"tiers": {}, "combined": {}}


def qualities(task: str) -> tuple[str, ...]:
    spec = tiers_of(task)
    return tuple(spec["tiers"]) + tuple(spec.get("combined", {}))


def tier_version(task: str) -> int:
    return int(tiers_of(task).get("version", 1))


def reference_key(task: str) -> str:
    """Scores of runs on a task's built tiers are keyed per tier version (version 1: `<task>@recipe`)."""
    version = tier_version(task)
    return f"{task}@recipe" if version == 1 else f"{task}@recipe-v{version}"


def version_of(task: str, checksum: str) -> str:
    """The tier version a dataset checksum belongs to, from tiers.json's recorded full-size checksums
    (`checksums`; `previous`: earlier versions', each quality one checksum or several, as builds on
    other library versions recorded them); "" if it is none of them."""
    spec = tiers_of(task)
    known = {str(spec.get("version", 1)): spec.get("checksums", {}), **spec.get("previous", {})}
    return next((v for v, sums in known.items() if any(checksum in _recorded(c) for c in sums.values())), "")


def _recorded(checksums: str | list[str] | None) -> list[str]:
    """A quality's recorded checksums: one, or those of builds on several library versions."""
    return [checksums] if isinstance(checksums, str) else list(checksums or [])


def dataset_path(task: str, quality: str, size: int = 0) -> Path:
    """<cache>/<task>[/v<version>]/<quality>[@<size>]: versions after the first in their own folder."""
    folder = cache_dir() / task.replace(":", "_")
    version = tier_version(task)
    folder = folder / f"v{version}" if version > 1 else folder
    return folder / (f"{quality}@{size}" if size else quality)


def is_dataset(path: str | Path) -> bool:
    return (Path(path) / "meta.json").is_file()


def load_meta(path: str | Path) -> dict:
    meta_file = Path(path) / "meta.json"
    if not meta_file.is_file():
        raise FileNotFoundError(f"{path}: not a marl-recipe dataset (no meta.json)")
    try:
        meta = json.loads(meta_file.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise CorruptDataset(f"{meta_file} is not JSON ({exc})") from None
    missing = [k for k in ("shapes", "checksum") if not isinstance(meta, dict) or k not in meta]
    if missing:  # what save_dataset writes and every reader relies on
        raise CorruptDataset(f"{meta_file} lacks {', '.join(missing)}: not written by recipe.data.store.save_dataset")
    return meta


class CorruptDataset(ValueError):
    """A dataset folder whose files do not agree with its meta.json (the message names the file)."""
