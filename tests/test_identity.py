"""What a result is stays what it was: the dataset cache is the project's (a data tool cannot
overwrite a built tier, and a cached tier that is not its build is rebuilt), a checkpoint that
cannot be loaded is set aside rather than failing every retry, and bad names and values are
refused in one line naming them (issue 26)."""

import subprocess
import warnings

import numpy as np
import pytest

from recipe.checkpoints import checkpoint_path
from recipe.config import RunConfig
from recipe.data import build as build_module
from recipe.data.store import load_meta, save_dataset
from recipe.tasks import get_task
from recipe.train import train
from tests.conftest import tiny_config, without_timings
from tests.test_data_tools import _cli
from tests.test_datasets import policy_root  # noqa: F401  (the fixture: a private simple_spread tier and cache)
from tests.test_train import _recipe


def test_data_tools_refuse_to_write_into_the_cache_and_an_overwritten_tier_is_rebuilt(policy_root, tmp_path):  # noqa: F811
    make_env = get_task("simple_spread").make_env
    tier = build_module.build("simple_spread", "expert", make_env)
    built = load_meta(tier)
    cache = tmp_path / "cache"
    out = _cli("combine", str(tier), str(tier), "--out", str(tier), data_dir=cache)
    assert out.returncode == 2 and "inside the dataset cache" in out.stderr and "Traceback" not in out.stderr
    assert load_meta(tier)["checksum"] == built["checksum"]
    # A tier replaced by hand (as the combine did before it was refused) is not served as the build.
    steps = {k: np.load(tier / f"{k}.npy") for k in ("obs", "state", "actions", "legal", "rewards", "terminated", "truncated")}
    doubled = {k: np.concatenate([v, v]) for k, v in steps.items()}
    save_dataset(tier, doubled, {"source": "marl-recipe data combine", "task": "simple_spread"})
    with pytest.warns(UserWarning, match="is not the build of simple_spread/expert"):
        again = build_module.build("simple_spread", "expert", make_env)
    assert load_meta(again)["checksum"] == built["checksum"] and load_meta(again)["transitions"] == built["transitions"]


def test_a_checkpoint_that_cannot_be_loaded_is_set_aside_and_the_run_starts_over(tmp_path):
    cfg = tiny_config(num_updates=30, log_every=10, eval_every=30, checkpoint_every=10, checkpoint_dir=str(tmp_path))
    ckpt = checkpoint_path(cfg)
    ckpt.write_bytes(b"half a checkpoint")  # a machine stopped mid-write by an older, non-atomic writer
    with pytest.warns(UserWarning, match="cannot be loaded"):
        result = train(cfg)
    assert result.status == "ok" and (tmp_path / f"{ckpt.name}.corrupt").read_bytes() == b"half a checkpoint"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fresh = train(cfg.model_copy(update={"checkpoint_dir": str(tmp_path / "other")}))
    assert without_timings(result.rows) == without_timings(fresh.rows)


def test_bad_names_and_values_are_refused_in_one_line(tmp_path):
    for value, field in (("alpha=inf", "alpha"), ("lr=nan", "lr")):
        proc = subprocess.run([*_recipe(), "train", value], capture_output=True, text=True, timeout=120)
        assert proc.returncode == 2 and f"{field}: Input should be a finite number" in proc.stderr and "Traceback" not in proc.stderr
    with pytest.raises(ValueError, match="finite"):
        RunConfig(alpha=float("inf"))
    for name in (".", ".."):
        spec = tmp_path / "dots.yaml"
        spec.write_text(f"name: '{name}'\nfixed: {{task: two_step_game}}\n")
        proc = subprocess.run([*_recipe(), "sweep", "plan", str(spec)], capture_output=True, text=True, timeout=120, cwd=tmp_path)
        assert proc.returncode == 2 and "is not a study name" in proc.stderr and "Traceback" not in proc.stderr
    spec.write_text("name: ok\nfixed: {task: two_step_game}\n")
    afile = tmp_path / "a_file"
    afile.write_text("")
    proc = subprocess.run([*_recipe(), "sweep", "run", str(spec), "--results", str(afile)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "is a file" in proc.stderr and "Traceback" not in proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file", "dots.yaml"]  # nothing written beside them


def test_data_commands_refuse_negative_counts_and_incomplete_folders(policy_root, tmp_path):  # noqa: F811
    tier = build_module.build("simple_spread", "expert", get_task("simple_spread").make_env)
    cache = tmp_path / "cache"
    out = _cli("subsample", str(tier), "--transitions", "-5", "--out", str(tmp_path / "sub"), data_dir=cache)
    assert out.returncode == 2 and "--transitions must be at least 1, got -5" in out.stderr and not (tmp_path / "sub").exists()
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "meta.json").write_text((tier / "meta.json").read_text())
    for f in tier.glob("*.npy"):
        if f.name != "rewards.npy":
            (broken / f.name).write_bytes(f.read_bytes())
    info = _cli("info", str(broken), data_dir=cache)
    assert info.returncode == 2 and "missing rewards.npy" in info.stderr and "Traceback" not in info.stderr


def _sweep(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([*_recipe(), "sweep", *args], capture_output=True, text=True, timeout=600)


def _done(spec, store) -> int:
    import json

    return json.loads(_sweep("status", str(spec), "--results", str(store), "--json").stdout.strip().splitlines()[-1])["done"]


@pytest.mark.slow  # ~25-30 s on an AVX2 core: in .ci/run's `pytest -m slow`, out of the default suite
def test_a_full_disk_stops_the_sweep_in_one_line_and_keeps_what_was_committed(tmp_path):
    import shutil

    disk = tmp_path / "disk"
    disk.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=4m", "tmpfs", str(disk)], capture_output=True).returncode != 0:
        pytest.skip("cannot mount a small tmpfs here (needs root)")
    try:
        spec, store = tmp_path / "full.yaml", disk / "store"
        fixed = "{task: two_step_game, num_updates: 20, log_every: 10, eval_every: 20, hidden_dim: 16, batch_sequences: 4}"
        run = ["run", str(spec), "--results", str(store), "--executor", "serial", "--no-progress"]
        spec.write_text(f"name: full\nfixed: {fixed}\nseeds: 4\npack: 1\n")
        assert _sweep(*run).returncode == 0
        (disk / "filler").write_bytes(b"\0" * (shutil.disk_usage(disk).free - 30_000))  # room for a run or two more
        spec.write_text(f"name: full\nfixed: {fixed}\nseeds: 12\npack: 1\n")
        full = _sweep(*run)
        assert full.returncode == 1, full.stderr
        assert "no space left on the device of" in full.stderr and "MB free" in full.stderr and "Traceback" not in full.stderr
        (disk / "filler").unlink()
        assert 4 <= _done(spec, store) < 12  # the first four and what fitted after them, readable
        assert _sweep(*run).returncode == 0 and _done(spec, store) == 12  # freed: the resume trains the rest
    finally:
        subprocess.run(["umount", "-l", str(disk)], capture_output=True)
