"""Our on-disk dataset format: one folder per dataset, one `.npy` per step field (memory-mapped
on load, so a multi-GB dataset is paged in as it is sampled) and `meta.json` with the metadata,
the shapes and the sha256 checksum of the arrays. Written into a temporary folder and renamed,
so a crash never leaves half a dataset."""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from recipe.data.offline import STEP_FIELDS, check_steps, episode_summary, steps_checksum

FORMAT = "marl-recipe-dataset/1"


def save_dataset(path: str | Path, steps: dict[str, np.ndarray], metadata: dict) -> dict:
    path = Path(path)
    check_steps(steps)
    meta = {
        "format": FORMAT,
        **metadata,
        **episode_summary(steps["rewards"], steps["terminated"], steps["truncated"]),
        "checksum": steps_checksum(steps),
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


def is_dataset(path: str | Path) -> bool:
    return (Path(path) / "meta.json").is_file()


def load_meta(path: str | Path) -> dict:
    meta_file = Path(path) / "meta.json"
    if not meta_file.is_file():
        raise FileNotFoundError(f"{path}: not a marl-recipe dataset (no meta.json)")
    return json.loads(meta_file.read_text())


def load_dataset(path: str | Path, mmap: bool = True) -> tuple[dict[str, np.ndarray], dict]:
    meta = load_meta(path)
    steps = {k: np.load(Path(path) / f"{k}.npy", mmap_mode="r" if mmap else None) for k in STEP_FIELDS}
    return steps, meta
