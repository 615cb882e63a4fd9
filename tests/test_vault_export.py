"""Our tiers out as OG-MARL vaults (issue 41, `recipe data export`): OG-MARL's folder naming and
leaves, read back bit for bit, trained on as the tier, and no half-written or overwritten export."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from recipe.cli import main
from recipe.config import RunConfig
from recipe.data.build import build
from recipe.data.export import export_vault, vault_leaves, vault_quality
from recipe.data.store import load_dataset
from recipe.data.vault import read_vault
from recipe.tasks import get_task
from tests.conftest import without_timings

TIERS = [("3hopper", "medium", 1500), ("simple_spread_discrete", "medium_replay", 300)]  # continuous; discrete with legal masks


@pytest.fixture
def cache(tmp_path, monkeypatch) -> Path:
    monkeypatch.setenv("RECIPE_DATA_DIR", str(tmp_path / "datasets"))
    return tmp_path


@pytest.mark.parametrize("task, quality, size", TIERS, ids=[t for t, _, _ in TIERS])
def test_an_exported_tier_reads_back_bit_for_bit(cache, task, quality, size):
    tier = build(task, quality, get_task(task).make_env, size=size)
    out = export_vault(tier, cache / "vaults")
    assert out == cache / "vaults" / f"{task}.vlt" / vault_quality(quality) and out.name in ("Medium", "Medium-Replay")
    steps, meta = load_dataset(tier)
    back, info = read_vault(out)
    for key, array in steps.items():
        assert back[key].dtype == array.dtype and np.array_equal(back[key], array), key
    assert (info["task"], info["checksum"], info["dataset_version"]) == (task, meta["checksum"], meta["dataset_version"])
    written = json.loads((out / "metadata.json").read_text())
    assert written["source"] == "marl-recipe build" and written["tier"] == quality and written["layout"]
    leaves = set(written["structure_shape"]) | {f"infos.{k}" for k in written["structure_shape"].get("infos", {})}
    assert {"observations", "actions", "rewards", "terminals", "truncations", "infos.state"} <= leaves
    assert ("infos.legals" in leaves) == meta["environment"]["discrete"]  # legal masks where the task has them
    assert written["structure_dtype"]["actions"] == ("int32" if meta["environment"]["discrete"] else "float32")


def test_training_on_the_export_is_training_on_the_tier(cache):
    out = export_vault(build("3hopper", "medium", get_task("3hopper").make_env, size=1500), cache / "vaults")
    base = dict(task="3hopper", num_updates=60, log_every=20, eval_every=60, eval_episodes=2, hidden_dim=16, device="cpu")
    from recipe.train import train

    tier, vault = train(RunConfig(**base, dataset="medium", dataset_size=1500)), train(RunConfig(**base, dataset=str(out)))
    assert vault.status == "ok" and without_timings(vault.rows) == without_timings(tier.rows)
    assert "eval_normalized_mean" in vault.rows[-1]  # scored against the tier's own reference
    assert vault.provenance == tier.provenance


def test_export_refuses_an_existing_target_and_leaves_nothing_half_written(cache, capsys, monkeypatch):
    vaults = cache / "vaults"
    assert main(["data", "export", "3hopper", "medium", "--size", "1500", "--vault", str(vaults)]) == 0
    target = vaults / "3hopper.vlt" / "Medium"
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["vault"] == str(target)
    before = sorted(p.name for p in target.iterdir())
    assert main(["data", "export", "3hopper", "medium", "--size", "1500", "--vault", str(vaults)]) == 2
    assert str(target) in capsys.readouterr().err and sorted(p.name for p in target.iterdir()) == before
    assert main(["data", "export", str(cache / "nothing"), "--vault", str(vaults)]) == 2
    assert "not a dataset folder" in capsys.readouterr().err
    assert main(["data", "export", "3hopper", "medium", "--size", "1500", "--vault", "/proc/no-vaults-here"]) == 2  # fault 11
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("recipe data export:") and "/proc/no-vaults-here" in err[0]

    import recipe.data.vault as vault_module

    real = vault_module._tensorstore()

    class FullDisk:  # tensorstore whose third leaf fails to open: the writer stops midway
        opened = 0

        def __getattr__(self, name):
            return getattr(real, name)

        def open(self, *args, **kwargs):
            FullDisk.opened += 1
            if FullDisk.opened == 3:
                raise OSError("disk full")
            return real.open(*args, **kwargs)

    monkeypatch.setattr(vault_module, "_tensorstore", FullDisk)
    tier = build("3hopper", "medium", get_task("3hopper").make_env, size=1500)
    with pytest.raises(OSError, match="disk full"):
        export_vault(tier, cache / "other")
    folder = cache / "other" / "3hopper.vlt"
    assert not (folder / "Medium").exists() and not (folder.exists() and any(folder.iterdir()))  # no hidden half either


@pytest.mark.interop
@pytest.mark.parametrize("task, quality, size", TIERS, ids=[t for t, _, _ in TIERS])
def test_flashbax_reads_the_export_as_our_tier(cache, task, quality, size):
    from flashbax.vault import Vault  # the interop extra: a missing install fails here, it does not skip

    tier = build(task, quality, get_task(task).make_env, size=size)
    out = export_vault(tier, cache / "vaults")
    experience = Vault(rel_dir=str(cache / "vaults"), vault_name=f"{task}.vlt", vault_uid=out.name).read().experience
    got = {k: v for k, v in experience.items() if k != "infos"} | {f"infos.{k}": v for k, v in experience.get("infos", {}).items()}
    steps, meta = load_dataset(tier)
    want = vault_leaves(steps, meta["environment"]["discrete"])
    assert set(got) == set(want)
    for key, array in want.items():
        assert np.asarray(got[key]).dtype == array.dtype and np.array_equal(np.asarray(got[key]), array), key
