"""A dataset known by its content. A stored run records what it trained on (`dataset_checksum`,
and for a built tier `dataset_version`, beside its run id, which stays as it is); `now()` says
what the run's dataset name holds today, from meta.json files and tiers.json, reading no arrays.
A run whose data has since changed is `stale` (sweeps/plan.py), and the report never averages it
with runs on the new data (`content_key`).

A built tier is one content per version: the full-size checksums tiers.json records for a version
are builds of that tier on other library versions (MuJoCo and MPE releases differ in the last
bits) and count as the same data. Any other checksum is other data. What cannot be told without
reading the arrays (an OG-MARL vault, a tier not built on this machine) counts as unchanged."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from recipe.data.meta import _recorded, dataset_path, is_dataset, load_meta, qualities, tier_version, tiers_of, version_of


@dataclass(frozen=True)
class Content:
    """What a dataset name holds now: a built tier's `version` ("" for other data), the checksums
    recorded as builds of that version (`builds`), and the files' checksum here ("" if unknown)."""

    version: str = ""
    builds: frozenset[str] = frozenset()
    checksum: str = ""

    def change(self, version: str, checksum: str) -> str:
        """Why a run that recorded (`version`, `checksum`) trained on other data; "" if it did not
        (or it cannot be told)."""
        if self.version and version and version != self.version:
            return f"tier version {version} -> {self.version}"
        if checksum in self.builds:
            return ""
        if self.checksum and checksum and checksum != self.checksum:
            return f"checksum {checksum[:12]} -> {self.checksum[:12]}"
        return ""


def now(task: str, dataset: str, size: int = 0) -> Content:
    """The content of `dataset` of `task` (a built tier's quality, with or without `<task>/`, or a
    dataset folder) as this machine has it."""
    quality = dataset[len(task) + 1 :] if dataset.startswith(f"{task}/") else dataset
    if quality in qualities(task):
        version = str(tier_version(task))
        builds = frozenset(_recorded(tiers_of(task).get("checksums", {}).get(quality))) if not size else frozenset()
        path = dataset_path(task, quality, size)
        meta = load_meta(path) if is_dataset(path) else {}
        built = meta.get("checksum", "") if str(meta.get("dataset_version", 1)) == version else ""
        return Content(version, builds, built)
    if dataset and is_dataset(Path(dataset).expanduser()):
        return Content(checksum=load_meta(Path(dataset).expanduser()).get("checksum", ""))
    return Content()


def recorded_version(task: str, version: str, checksum: str) -> str:
    """A run's tier version: recorded since tiers had versions, else known by its checksum."""
    return version or (version_of(task, checksum) if checksum else "")


def content_key(task: str, version: str, checksum: str) -> str:
    """One label per content a stored run trained on: `v<version>` for a built tier's recorded
    builds, else the checksum's first 8 digits (after the version, if any)."""
    version = recorded_version(task, version, checksum)
    if version and checksum in _version_checksums(task, version):
        return f"v{version}"
    return f"v{version} {checksum[:8]}" if version else checksum[:8]


def _version_checksums(task: str, version: str) -> list[str]:
    spec = tiers_of(task)
    sums = spec.get("checksums", {}) if str(spec.get("version", 1)) == version else spec.get("previous", {}).get(version, {})
    return [c for q in sums.values() for c in _recorded(q)]
