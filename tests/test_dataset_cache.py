"""A dataset is read once per process (recipe.data.steps.cached): consecutive runs on the same
dataset folder or vault share its tensors while its files stay the same, and its checksum is the
one meta.json records (verified once per version of the files), never the arrays hashed again."""

from __future__ import annotations

import os
import shutil

import numpy as np
import pytest

import recipe.data.offline as offline
from recipe.bench import SHAPES, random_data
from recipe.config import RunConfig
from recipe.data.offline import OfflineData
from recipe.data.steps import CACHE_ENV, clear_cache, steps_checksum
from recipe.data.store import CorruptDataset, load_dataset, open_dataset, save_dataset
from recipe.datasets import _read
from recipe.envs import two_step
from recipe.run import open_run
from recipe.tasks import get_task


@pytest.fixture(autouse=True)
def _empty_cache():
    clear_cache()
    yield
    clear_cache()


def _saved(folder, steps=None, **meta):
    steps = two_step.uniform_dataset_arrays() if steps is None else steps
    return save_dataset(folder, steps, {"task": "two_step_game", "quality": "uniform", "source": "test", **meta}), steps


def _arrays(data: OfflineData) -> dict[str, np.ndarray]:
    """The step dict of some OfflineData (flags from its terminated; no truncations)."""
    t = len(data.terminated)
    return {
        "obs": data.obs.numpy(),
        "state": data.state.numpy(),
        "actions": data.actions.numpy(),
        "legal": data.legal.numpy(),
        "rewards": data.rewards.numpy(),
        "terminated": data.terminated.numpy().astype(bool),
        "truncated": np.zeros(t, bool),
    }


def test_the_recorded_checksum_is_the_hashed_one(tmp_path, monkeypatch):
    folder = tmp_path / "uniform"
    meta, steps = _saved(folder)
    hashed = OfflineData.from_steps(steps).checksum
    assert meta["checksum"] == hashed == steps_checksum(load_dataset(folder)[0])
    assert open_dataset(folder).checksum == hashed  # first load: verified, stamped in .verified
    bench = _arrays(random_data(SHAPES["6halfcheetah"], 3000))  # a tier-shaped dataset too
    _saved(tmp_path / "hc", bench)
    assert open_dataset(tmp_path / "hc").checksum == OfflineData.from_steps(bench).checksum

    clear_cache()
    monkeypatch.setattr(offline, "steps_checksum", lambda steps: pytest.fail("a verified folder's arrays were hashed again"))
    data = get_task("two_step_game").dataset(str(folder))
    assert data.checksum == hashed and data.metadata["layout"] == "matrix"
    loaded, meta = load_dataset(folder)
    direct = OfflineData.from_steps(loaded, meta, checksum=meta["checksum"])
    assert np.shares_memory(direct.obs.numpy(), loaded["obs"])  # the memory-mapped file, not a copy
    assert direct.to(direct.obs.device).obs.data_ptr() == direct.obs.data_ptr()  # to() its own device copies nothing


def test_bit_rot_that_keeps_size_and_mtime_is_caught_on_the_next_boot_or_machine(tmp_path, monkeypatch):
    # Fault 7 of issue 41: `.verified` stamped sizes and mtimes only, so a flipped bit on the disk was
    # trusted forever and the run recorded the original checksum. It is hashed again once per boot.
    from recipe.data import store

    folder = tmp_path / "uniform"
    _saved(folder)
    load_dataset(folder)  # verified and stamped on this boot
    obs = folder / "obs.npy"
    before = obs.stat()
    raw = bytearray(obs.read_bytes())
    raw[-3] ^= 0x10  # inside the array's data
    obs.write_bytes(bytes(raw))
    os.utime(obs, ns=(before.st_atime_ns, before.st_mtime_ns))  # rot keeps the size and the mtime
    load_dataset(folder)  # the same boot trusts its stamp (the cheap path every run takes)
    monkeypatch.setattr(store, "machine_boot", lambda: "another-boot")
    with pytest.raises(CorruptDataset, match="obs.npy"):
        load_dataset(folder)


def test_a_second_run_shares_the_first_runs_data(tmp_path):
    folder = tmp_path / "uniform"
    _saved(folder)
    cfg = RunConfig(task="two_step_game", dataset=str(folder))
    _, first = open_run(cfg)
    _, second = open_run(cfg)
    assert second.obs is first.obs and second.obs.untyped_storage().data_ptr() == first.obs.untyped_storage().data_ptr()
    assert second.sample_positions is first.sample_positions and second.checksum == first.checksum
    assert second.metadata == first.metadata and second.metadata is not first.metadata  # each run its own metadata
    second.metadata["layout"] = "changed"
    assert open_run(cfg)[1].metadata["layout"] == "matrix"


def test_a_rewritten_folder_is_read_again(tmp_path):
    folder = tmp_path / "uniform"
    _saved(folder)
    old = open_dataset(folder)
    steps = two_step.uniform_dataset_arrays()
    steps["rewards"] = steps["rewards"] * 2
    meta, _ = _saved(folder, steps)
    new = open_dataset(folder)
    assert new.obs is not old.obs and new.checksum == meta["checksum"] != old.checksum
    assert open_dataset(folder).obs is new.obs

    file = folder / "rewards.npy"  # changed in place, the same size: verified again, and refused
    with open(file, "r+b") as f:
        f.seek(-4, os.SEEK_END)
        f.write(b"\xff\xff\xff\x7f")
    stat = file.stat()
    os.utime(file, ns=(stat.st_atime_ns, stat.st_mtime_ns + 1_000_000))  # a distinct mtime, whatever the clock's grain
    with pytest.raises(CorruptDataset, match="rewards.npy does not match"):
        open_dataset(folder)


def test_the_cache_is_bounded(tmp_path, monkeypatch):
    monkeypatch.setenv(CACHE_ENV, "1")
    for name in "ab":
        _saved(tmp_path / name)
    a = open_dataset(tmp_path / "a")
    assert open_dataset(tmp_path / "a").obs is a.obs
    open_dataset(tmp_path / "b")
    assert open_dataset(tmp_path / "a").obs is not a.obs  # b pushed it out
    monkeypatch.setenv(CACHE_ENV, "0")
    clear_cache()
    assert open_dataset(tmp_path / "a").obs is not open_dataset(tmp_path / "a").obs


def test_a_vault_is_read_once(tmp_path):
    from recipe.data.vault import write_vault
    from tests.test_vault import Recorder, stack

    rec = Recorder(n=2, obs_dim=4, seed=1)

    def leaves(plan):
        out = stack([rec.row(plan, extra=0)])
        out["actions"] = rec.rng.uniform(-1, 1, (1, 7, 2, 1)).astype(np.float32)
        return out

    quality = write_vault(tmp_path / "v.vlt" / "Good", leaves([(3, "terminal"), (4, "truncation")]), 7)
    first = _read("task", str(quality), None)
    assert _read("task", str(quality), None).obs is first.obs
    shutil.rmtree(quality)
    write_vault(quality, leaves([(5, "terminal"), (2, "terminal")]), 7)
    again = _read("task", str(quality), None)
    assert again.obs is not first.obs and again.checksum != first.checksum
