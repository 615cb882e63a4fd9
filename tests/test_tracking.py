"""Live tracking with TensorBoard, read back with TensorBoard's own reader: a run's curves land in
event files as it trains, grouped by design cell; a sweep's --track puts every run under its store;
tracking changes no run id and nothing in the Parquet store."""

from __future__ import annotations

import subprocess

import pytest

from recipe.config import RunConfig
from recipe.tracking import run_logdir
from recipe.train import train
from tests.test_train import _recipe

event_accumulator = pytest.importorskip("tensorboard.backend.event_processing.event_accumulator")

TINY = dict(task="two_step_game", num_updates=60, log_every=20, eval_every=30, eval_episodes=1, device="cpu")


def _scalars(logdir) -> dict[str, list[tuple[int, float]]]:
    acc = event_accumulator.EventAccumulator(str(logdir))
    acc.Reload()
    return {tag: [(e.step, e.value) for e in acc.Scalars(tag)] for tag in acc.Tags()["scalars"]}


def test_a_tracked_run_writes_its_rows_as_tensorboard_scalars(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # where an untracked run would write, were tracking on by default (./tensorboard)
    cfg = RunConfig(**TINY, tracking="tensorboard", tracking_dir=str(tmp_path / "tb"))
    assert cfg.run_id() == RunConfig(**TINY).run_id()  # an execution setting: same run, same id
    result = train(cfg)
    logdir = run_logdir(cfg)
    assert logdir.relative_to(tmp_path / "tb").parts[:3] == ("two_step_game", "uniform", "mix+td+brac+svn")
    scalars = _scalars(logdir)
    logged = result.rows
    assert [s for s, _ in scalars["train/td_loss_raw"]] == [r["step"] for r in logged]
    assert [v for _, v in scalars["train/td_loss_raw"]] == pytest.approx([r["td_loss_raw"] for r in logged], rel=1e-6)
    evals = [r for r in logged if "eval_return_mean" in r]
    assert [s for s, _ in scalars["eval/return_mean"]] == [30, 60] == [r["step"] for r in evals]
    train(RunConfig(**TINY, seed=1))  # tracking off (the default): nothing is written
    assert not any((tmp_path / "tensorboard").glob("**/*"))


def test_sweep_track_logs_every_run_under_the_store_grouped_by_cell(tmp_path):
    spec = tmp_path / "tracked.yaml"
    fixed = ", ".join(f"{k}: {v}" for k, v in TINY.items())
    spec.write_text(f"name: tracked\nfixed: {{{fixed}}}\ngrid: {{decomposition: [mix, vdn]}}\nseeds: 1\n")
    store = tmp_path / "store"
    proc = subprocess.run(
        [*_recipe(), "sweep", "run", str(spec), "--results", str(store), "--executor", "serial", "--track", "--no-progress"],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    cells = sorted(p.name for p in (store / "tensorboard" / "two_step_game" / "uniform").iterdir())
    assert cells == ["mix+td+brac+svn", "vdn+td+brac+actor"]
    for cell in cells:
        (run,) = (store / "tensorboard" / "two_step_game" / "uniform" / cell).iterdir()
        assert run.name.startswith("seed0-") and "eval/return_mean" in _scalars(run)
    status = subprocess.run(
        [*_recipe(), "sweep", "status", str(spec), "--results", str(store)], capture_output=True, text=True, timeout=300
    )
    assert "2 done" in status.stdout + status.stderr  # the same run ids as untracked runs: the store is unchanged
