"""Our on-disk dataset format: one folder per dataset, one `.npy` per step field (memory-mapped
on load, so a multi-GB dataset is paged in as it is sampled) and `meta.json` with the metadata,
the shapes and the sha256 checksum of the arrays. Written into a temporary folder and renamed,
so a crash never leaves half a dataset."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from recipe.data.meta import CorruptDataset, is_dataset, load_meta
from recipe.data.steps import STEP_FIELDS, cached, check_steps, episode_summary, steps_checksums

if TYPE_CHECKING:  # torch: imported when a run reads a dataset, not by plans reading its metadata
    from recipe.data.offline import OfflineData

FORMAT = "marl-recipe-dataset/1"


def save_dataset(path: str | Path, steps: dict[str, np.ndarray], metadata: dict) -> dict:
    path = Path(path)
    check_steps(steps)
    checksum, fields = steps_checksums(steps)
    meta = {
        "format": FORMAT,
        **metadata,
        **episode_summary(steps["rewards"], steps["terminated"], steps["truncated"]),
        "checksum": checksum,
        "field_checksums": fields,
        "shapes": {k: list(np.shape(steps[k])) for k in STEP_FIELDS},
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}."))
    try:
        for key in STEP_FIELDS:
            np.save(tmp / f"{key}.npy", np.ascontiguousarray(steps[key]))
        (tmp / "meta.json").write_text(json.dumps(meta, indent=1))
        # Two runs of a sweep may build the same dataset at once: swap by renames, never delete in
        # place, so a reader that already opened (memory-mapped) the other copy keeps reading it.
        old = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}.old."))
        if path.exists():
            os.replace(path, old / "dataset")
        try:
            os.replace(tmp, path)
        except OSError:  # another builder's copy landed in between: the same data, keep it
            if not is_dataset(path):
                raise
            shutil.rmtree(tmp, ignore_errors=True)
        shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return meta


def meta_sizes(meta: dict) -> dict[str, int]:
    """agents, obs_dim, state_dim and action_dim of a dataset, from its meta.json's shapes."""
    shapes = meta["shapes"]
    return {"agents": shapes["obs"][1], "obs_dim": shapes["obs"][2], "state_dim": shapes["state"][1], "action_dim": shapes["actions"][2]}


VERIFIED = ".verified"  # the sizes and mtimes of the files whose checksum was last verified


def load_dataset(path: str | Path, mmap: bool = True, verify: bool = True) -> tuple[dict[str, np.ndarray], dict]:
    """The arrays (memory-mapped) and meta.json of a dataset folder. Each file must load with the
    shape meta.json says; with `verify`, their checksums must match meta.json's (each field's, and
    `checksum`, the arrays' steps_checksum), checked once per version of the files (their sizes and
    mtimes, kept in `.verified`). CorruptDataset otherwise."""
    path = Path(path)
    meta = load_meta(path)
    steps = {}
    for key in STEP_FIELDS:
        file = path / f"{key}.npy"
        try:
            steps[key] = np.load(file, mmap_mode="r" if mmap else None)
        except (ValueError, OSError, EOFError) as exc:
            raise CorruptDataset(f"dataset file {file} cannot be read ({exc})") from None
        if "shapes" in meta and list(steps[key].shape) != list(meta["shapes"][key]):
            raise CorruptDataset(f"dataset file {file} has shape {list(steps[key].shape)}, meta.json says {meta['shapes'][key]}")
    if verify:
        _verify(path, steps, meta)
    return steps, meta


def machine_boot() -> str:
    """This machine and boot (/etc/machine-id, the kernel's boot_id): a dataset's files are hashed
    again once on each, so bit rot on a disk (which changes no size or mtime) is caught at the next
    boot or on the next machine, at the cost of one hash of the files there."""
    parts = []
    for name in ("/etc/machine-id", "/proc/sys/kernel/random/boot_id"):
        try:
            parts.append(Path(name).read_text().strip())
        except OSError:
            parts.append("")
    return hashlib.sha256(" ".join(parts).encode()).hexdigest()[:16]


def _verify(path: Path, steps: dict[str, np.ndarray], meta: dict) -> None:
    stats = {k: (path / f"{k}.npy").stat() for k in STEP_FIELDS}
    stamp = {k: [st.st_size, st.st_mtime_ns] for k, st in stats.items()}
    record = {"checksum": meta.get("checksum"), "files": stamp, "machine_boot": machine_boot()}
    try:
        if json.loads((path / VERIFIED).read_text()) == record:
            return
    except (FileNotFoundError, json.JSONDecodeError):
        pass
    fields = meta.get("field_checksums")
    checksum, found = steps_checksums(steps)
    if fields:
        for key in STEP_FIELDS:
            if found[key] != fields[key]:
                raise CorruptDataset(f"dataset file {path / f'{key}.npy'} does not match the checksum in {path / 'meta.json'}")
    if meta.get("checksum") and checksum != meta["checksum"]:
        raise CorruptDataset(f"dataset {path}: its .npy files do not match the checksum in meta.json (one of them changed)")
    try:
        (path / VERIFIED).write_text(json.dumps(record))
    except OSError:  # a read-only cache: verified again next time
        pass


def files_version(path: str | Path) -> tuple:
    """What changes when a folder's files do: the inode, size and mtime of each file under it (the
    hidden ones, such as `.verified`, aside). Cheap: it stats, reads nothing."""
    path = Path(path)
    out = []
    folders = [path]
    while folders:
        folder = folders.pop()
        with os.scandir(folder) as entries:
            for entry in entries:
                if entry.name.startswith("."):
                    continue
                if entry.is_dir():
                    folders.append(Path(entry.path))
                else:
                    st = entry.stat()
                    out.append((os.path.relpath(entry.path, path), st.st_ino, st.st_size, st.st_mtime_ns))
    return (path.stat().st_ino, *sorted(out))


def open_dataset(path: str | Path) -> OfflineData:
    """A dataset folder as OfflineData, read once per process while its files stay the same
    (recipe.data.steps.cached); its checksum is meta.json's, which load_dataset verified (or
    found stamped in `.verified`), not the arrays hashed again: the same string."""
    path = Path(path)

    def load() -> OfflineData:
        from recipe.data.offline import OfflineData

        steps, meta = load_dataset(path)
        return OfflineData.from_steps(steps, meta, checksum=meta.get("checksum"))

    return cached(("dataset", str(path.resolve())), files_version(path), load)
