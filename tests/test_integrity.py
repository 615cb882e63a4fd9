"""Dataset integrity with the real command line: a built tier whose cached file was changed in place
(same size) or cut short is rebuilt to its own checksum; a user's dataset folder in that state, or
a damaged vault, is refused in one line naming the file."""

from __future__ import annotations

import json
import os
import shutil
import subprocess

import numpy as np
import pytest

from tests.test_train import _recipe


def _cli(*args: str, data_dir) -> subprocess.CompletedProcess:
    env = {**os.environ, "RECIPE_DATA_DIR": str(data_dir)}
    return subprocess.run([*_recipe(), *args], capture_output=True, text=True, timeout=600, env=env)


def _flip(file, offset_from_end: int = 64) -> None:
    """Change bytes in place inside the array data: the file keeps its size."""
    with open(file, "r+b") as f:
        f.seek(-offset_from_end, os.SEEK_END)
        data = f.read(8)
        f.seek(-offset_from_end, os.SEEK_END)
        f.write(bytes(b ^ 0xFF for b in data))


@pytest.mark.slow  # over 35 s on a 2-core AVX2 machine: .ci/run's slow group
def test_a_corrupt_built_tier_is_rebuilt_and_a_corrupt_folder_refused(tmp_path):
    # simple_spread_discrete: its version-1 tier is 10K transitions of a policy (simple_spread's version 2 is 100K of a
    # scripted controller, minutes to build three times)
    built = _cli("data", "build", "simple_spread_discrete", "expert", data_dir=tmp_path)
    assert built.returncode == 0, built.stderr
    info = json.loads(built.stdout.strip().splitlines()[-1])
    folder, checksum = tmp_path / "simple_spread_discrete" / "expert", info["checksum"]

    copy = tmp_path / "mine" / "expert"
    shutil.copytree(folder, copy)
    _flip(folder / "obs.npy")
    again = _cli("data", "info", "simple_spread_discrete/expert", "--json", data_dir=tmp_path)
    assert again.returncode == 0 and "obs.npy does not match the checksum" in again.stderr and "rebuilding" in again.stderr
    assert json.loads(again.stdout.strip().splitlines()[-1])["checksum"] == checksum
    assert np.load(folder / "obs.npy").shape[0] == 10_000

    with open(folder / "rewards.npy", "r+b") as f:  # cut short
        f.truncate(os.path.getsize(folder / "rewards.npy") // 2)
    assert (
        json.loads(_cli("data", "info", "simple_spread_discrete/expert", "--json", data_dir=tmp_path).stdout.strip().splitlines()[-1])[
            "checksum"
        ]
        == checksum
    )

    _flip(copy / "actions.npy")
    run = _cli(
        "train", "task=simple_spread_discrete", f"dataset={copy}", "num_updates=5", "hidden_dim=8", "hidden_layers=1", data_dir=tmp_path
    )
    assert run.returncode == 2 and "Traceback" not in run.stderr
    assert f"dataset file {copy / 'actions.npy'} does not match the checksum" in run.stderr
    with open(copy / "state.npy", "r+b") as f:
        f.truncate(100)
    run = _cli("train", "task=simple_spread_discrete", f"dataset={copy}", "num_updates=5", data_dir=tmp_path)
    assert run.returncode == 2 and f"dataset file {copy / 'state.npy'} cannot be read" in run.stderr


def test_a_damaged_vault_is_refused_naming_it(tmp_path):
    from recipe.data.vault import write_vault
    from recipe.envs.omiga import OmigaMuJoCo
    from tests.test_paper_layouts import _episodes, omiga_leaves

    quality = write_vault(
        tmp_path / "og-marl/omiga/mamujoco/3hopper.vlt/Expert", omiga_leaves(_episodes(OmigaMuJoCo("3hopper"), 2, None, 1))
    )
    chunks = sorted((p for p in quality.rglob("*") if p.is_file() and p.parent.name == "d"), key=lambda p: p.stat().st_size)
    for chunk in chunks:  # every data file of the OCDBT store: no leaf survives
        with open(chunk, "r+b") as f:
            size = os.path.getsize(chunk)
            f.seek(size // 2)
            f.write(b"\x00" * min(64, size - size // 2))
    run = _cli("train", "task=3hopper", "dataset=omiga/mamujoco/3hopper/Expert", "num_updates=5", data_dir=tmp_path)
    assert run.returncode == 2 and "Traceback" not in run.stderr and str(quality) in run.stderr, run.stderr[-2000:]
