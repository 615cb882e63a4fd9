"""Long runs checkpoint by default, outside the run id, into the store's `.checkpoints/`: a sweep
killed mid-run (kill -9 of the driver) resumes the run from its last checkpoint to the rows an
uninterrupted run writes, bit for bit on one machine (issue 26)."""

import os
import signal
import subprocess
import time

import pytest

from analysis import load
from recipe.checkpoints import AUTO_CHECKPOINT_UPDATES, checkpoint_every, checkpoint_path
from recipe.config import RunConfig
from recipe.run import TIMING_KEYS
from tests.test_train import _recipe


def test_long_runs_checkpoint_every_tenth_by_default_and_the_interval_is_not_identity():
    long, short = RunConfig(num_updates=AUTO_CHECKPOINT_UPDATES), RunConfig(num_updates=AUTO_CHECKPOINT_UPDATES - 1)
    assert checkpoint_every(long) == AUTO_CHECKPOINT_UPDATES // 10 and checkpoint_every(short) == 0
    assert checkpoint_every(short.model_copy(update={"checkpoint_interval": 500})) == 500
    assert checkpoint_every(long.model_copy(update={"checkpoint_interval": 0})) == 0
    assert checkpoint_every(long.model_copy(update={"checkpoint_every": 7})) == 7  # the old field still wins
    moved = RunConfig(num_updates=AUTO_CHECKPOINT_UPDATES, checkpoint_interval=123, checkpoint_dir="/somewhere")
    assert moved.run_id() == long.run_id()
    assert checkpoint_path(long) is None and checkpoint_path(moved).name == f"{long.run_id()}.pt"


SPEC = """
name: long
fixed: {task: two_step_game, num_updates: 2000, log_every: 250, eval_every: 1000, hidden_dim: 16, batch_sequences: 4,
        sequence_length: 5, checkpoint_interval: INTERVAL}
seeds: 1
"""


def _sweep(spec, root, **popen) -> subprocess.Popen:
    cmd = [*_recipe(), "sweep", "run", str(spec), "--results", str(root), "--executor", "serial", "--no-progress"]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, **popen)


def _curves(root):
    curves = load(root).curves.sort_values("step")
    return curves.drop(columns=[c for c in curves if c in TIMING_KEYS]).reset_index(drop=True)


def test_a_sweep_killed_mid_run_resumes_from_the_default_checkpoint_folder(tmp_path):
    spec = tmp_path / "long.yaml"
    spec.write_text(SPEC.replace("INTERVAL", "200"))
    root = tmp_path / "killed"
    first = _sweep(spec, root, start_new_session=True)
    folder, deadline = root / ".checkpoints", time.monotonic() + 300
    while not any(folder.glob("*.pt")) and time.monotonic() < deadline and first.poll() is None:
        time.sleep(0.05)
    if first.poll() is not None:
        pytest.fail(f"the run ended before its first checkpoint: {first.communicate()[1][-2000:]}")
    time.sleep(0.3)  # a few hundred updates past the checkpoint: those are redone
    os.killpg(first.pid, signal.SIGKILL)
    first.wait()
    (ckpt,) = folder.glob("*.pt")
    assert ckpt.stat().st_size > 0
    resumed = _sweep(spec, root)
    out, err = resumed.communicate(timeout=600)
    assert resumed.returncode == 0, err
    assert not any(folder.glob("*.pt"))  # finished: its checkpoint is gone
    spec.write_text(SPEC.replace("INTERVAL", "0"))  # the same run id, never checkpointed
    alone = _sweep(spec, tmp_path / "alone")
    assert alone.communicate(timeout=600) and alone.returncode == 0
    assert _curves(root).equals(_curves(tmp_path / "alone"))


def test_sweep_status_names_the_runs_held_mid_way_by_a_checkpoint(tmp_path, capsys):
    import json

    from analysis.study import load_study
    from recipe.cli import main
    from recipe.packed import train_packed
    from recipe.train import train

    spec = tmp_path / "mid.yaml"
    spec.write_text(SPEC.replace("INTERVAL", "500").replace("seeds: 1", "grid: {decomposition: [mix, vdn]}\nseeds: 2"))
    store = tmp_path / "store"
    runs = [r.model_copy(update={"checkpoint_dir": str(store / ".checkpoints")}) for r in load_study(str(spec), str(store))[1]]
    mix = [r for r in runs if r.decomposition == "mix"]
    vdn = [r for r in runs if r.decomposition == "vdn"]
    train_packed(mix, stop_at=1000)  # a pack of two, one file per member
    train(vdn[0], stop_at=500)  # a run alone
    assert main(["sweep", "status", str(spec), "--results", str(store), "--json"]) == 0
    status = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert status["checkpointed"] == {mix[0].run_id(): 1000, mix[1].run_id(): 1000, vdn[0].run_id(): 500}
    assert main(["sweep", "status", str(spec), "--results", str(store)]) == 0
    assert "3 runs mid-way (1 at update 500 of 2,000, 2 at update 1,000 of 2,000)" in capsys.readouterr().out


def test_a_full_disk_during_a_checkpoint_stops_cleanly_and_the_run_resumes(tmp_path, monkeypatch):
    # Fault 5 of issue 41: torch's "enforce fail at inline_container.cc" from a checkpoint write on a
    # full disk stored the run as failed. Now the write fails as OSError(ENOSPC), which stops the study
    # (the driver's clean full-disk stop), the previous checkpoint intact, and a resume finishes it.
    import errno

    import recipe.loop as loop
    from jobs.serial import execute
    from recipe.train import train
    from tests.conftest import without_timings

    cfg = RunConfig(task="two_step_game", num_updates=90, log_every=30, eval_every=90, checkpoint_every=30, checkpoint_dir=str(tmp_path))
    straight = train(cfg.model_copy(update={"checkpoint_dir": ""}))
    real = loop.torch.save
    calls = {"n": 0}

    def fills_the_disk(payload, f):
        calls["n"] += 1
        if calls["n"] == 2:  # the second checkpoint: the disk is full
            with open("/dev/full", "wb") as sink:
                sink.write(b"\0" * (1 << 20))
        real(payload, f)

    monkeypatch.setattr(loop.torch, "save", fills_the_disk)
    with pytest.raises(OSError) as stopped:
        execute([cfg])
    assert stopped.value.errno == errno.ENOSPC
    assert [p.name for p in tmp_path.iterdir()] == [f"{cfg.run_id()}.pt"]  # the first checkpoint, no half of the second
    monkeypatch.setattr(loop.torch, "save", real)
    resumed = train(cfg)
    assert resumed.status == "ok" and without_timings(resumed.rows) == without_timings(straight.rows)


def test_another_runs_checkpoint_under_this_runs_name_is_set_aside_not_failed_on(tmp_path):
    # Fault 9 of issue 41 (its second half): a loadable checkpoint of another run under this run's
    # name failed the run at every retry. It is moved aside with a warning, and the run trains from 0.
    from recipe.train import train
    from tests.conftest import without_timings

    ckpt = dict(checkpoint_every=30, checkpoint_dir=str(tmp_path))
    mine = RunConfig(task="two_step_game", num_updates=60, log_every=30, eval_every=60, seed=0, **ckpt)
    other = mine.model_copy(update={"seed": 1})
    assert train(other, stop_at=30).status == "interrupted"
    os.replace(checkpoint_path(other), checkpoint_path(mine))  # a file copied under the wrong name
    with pytest.warns(UserWarning, match=f"belongs to run {other.run_id()}"):
        result = train(mine)
    assert result.status == "ok" and result.resumed_from == 0
    assert without_timings(result.rows) == without_timings(train(mine.model_copy(update={"checkpoint_dir": ""})).rows)
    assert (tmp_path / f"{mine.run_id()}.pt.foreign").is_file()
