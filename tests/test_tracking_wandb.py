"""Live tracking with Weights & Biases (issue 41), offline: one W&B run per run id, with the run's
project, design-cell group, active config, every logged row as history at its step and its final
metrics as summary; a sweep's `--track wandb` gives each run, packed members included, its own.

Read back from the offline run's transaction log (`run-<id>.wandb`) with wandb's own record schema
(wandb.proto.wandb_internal_pb2.Record). wandb 0.32 ships no Python reader of that file (its Go core
reads it), so `records` undoes only the file's framing, LevelDB's log format under wandb's 7-byte
header; every field comes from the decoded records, nothing from grepping files."""

from __future__ import annotations

import json
import struct
import subprocess
from pathlib import Path

import pytest

from recipe.config import RunConfig
from recipe.tracking import design_cell, scalars
from recipe.train import train
from tests.test_train import _recipe

pytest.importorskip("wandb")  # in the test extra; the `wandb` extra for users
from wandb.proto import wandb_internal_pb2  # noqa: E402

TINY = dict(task="two_step_game", num_updates=60, log_every=20, eval_every=30, eval_episodes=1, device="cpu")
BLOCK, FULL, FIRST, MIDDLE, LAST = 32768, 1, 2, 3, 4


def records(path: Path) -> list:
    data = path.read_bytes()
    assert data[:4] == b":W&B", path  # wandb's header: ident, magic, version (7 bytes)
    pos, pieces, out = 7, b"", []
    while pos + 7 <= len(data):
        left = BLOCK - pos % BLOCK
        if left < 7:  # a block's tail too short for a header is padding
            pos += left
            continue
        _, length, kind = struct.unpack("<IHB", data[pos : pos + 7])
        chunk, pos = data[pos + 7 : pos + 7 + length], pos + 7 + length
        if kind == FULL:
            out.append(chunk)
        elif kind in (FIRST, MIDDLE):
            pieces += chunk
        elif kind == LAST:
            out.append(pieces + chunk)
            pieces = b""
    decoded = []
    for chunk in out:
        record = wandb_internal_pb2.Record()
        record.ParseFromString(chunk)
        decoded.append(record)
    return decoded


def offline_run(root: Path, run_id: str) -> dict:
    """What the offline run of `run_id` under `root` holds: its run record, history and summary."""
    (log,) = root.glob(f"wandb/offline-run-*-{run_id}/run-{run_id}.wandb")
    out = {"history": [], "summary": {}}
    for r in records(log):
        kind = r.WhichOneof("record_type")
        if kind == "run":
            run = r.run
            config = {i.key: json.loads(i.value_json) for i in run.config.update if i.key != "_wandb"}
            out.update(id=run.run_id, name=run.display_name, group=run.run_group, project=run.project, config=config)
        elif kind == "history":
            out["history"].append({_key(i): json.loads(i.value_json) for i in r.history.item})
        elif kind == "summary":
            out["summary"].update({_key(i): json.loads(i.value_json) for i in r.summary.update if _key(i)})
    return out


def _key(item) -> str:
    """A record item's name: `key`, or for names with a slash (train/..., eval/...) `nested_key`."""
    return item.key or "/".join(item.nested_key)


def _history(run: dict) -> list[dict]:
    return [{k: v for k, v in row.items() if not k.startswith("_")} | {"step": row["_step"]} for row in run["history"]]


def _expected(rows: list[dict]) -> list[dict]:
    return [scalars(r) | {"step": r["step"]} for r in rows]


def test_a_wandb_run_holds_the_runs_config_rows_and_final_metrics(tmp_path, monkeypatch):
    monkeypatch.delenv("WANDB_MODE", raising=False)
    monkeypatch.delenv("WANDB_API_KEY", raising=False)
    monkeypatch.setenv("NETRC", str(tmp_path / "no-netrc"))  # not configured: offline, no network needed
    cfg = RunConfig(**TINY, tracking="wandb", tracking_dir=str(tmp_path / "wb"))
    assert cfg.run_id() == RunConfig(**TINY).run_id()  # an execution setting: same run, same id
    result = train(cfg)
    run = offline_run(tmp_path / "wb", cfg.run_id())
    assert (run["id"], run["name"], run["project"]) == (cfg.run_id(), cfg.run_id(), "marl-recipe")
    assert run["group"] == "/".join(design_cell(cfg)) == "two_step_game/uniform/mix+td+brac+svn"
    assert run["config"] == json.loads(json.dumps(cfg.active()))
    assert _history(run) == _expected(result.rows)  # every logged row, at its update step
    assert run["summary"]["eval/return_mean"] == result.rows[-1]["eval_return_mean"]
    assert run["summary"]["train/td_loss_raw"] == result.rows[-1]["td_loss_raw"]


def test_sweep_track_wandb_gives_every_run_and_packed_member_its_own_run(tmp_path):
    spec = tmp_path / "tracked.yaml"
    fixed = ", ".join(f"{k}: {v}" for k, v in TINY.items())
    spec.write_text(f"name: tracked_wandb\nfixed: {{{fixed}}}\ngrid: {{decomposition: [mix, vdn]}}\nseeds: 2\npack: 2\n")
    store = tmp_path / "store"
    env = {"WANDB_MODE": "offline"}
    proc = subprocess.run(
        [*_recipe(), "sweep", "run", str(spec), "--results", str(store), "--executor", "serial", "--track", "wandb", "--no-progress"],
        capture_output=True, text=True, timeout=600, env={**__import__("os").environ, **env},
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    import pandas as pd

    runs = pd.read_parquet(store / "runs")
    assert len(runs) == 4 and set(runs["pack_size"]) == {2}  # tracked runs still pack
    for run_id in runs["run_id"]:
        run = offline_run(store / "wandb", run_id)
        assert run["project"] == "tracked_wandb" and run["id"] == run_id and len(run["history"]) == 4  # rows at 20, 30, 40, 60


def test_tracking_wandb_without_the_package_says_how_to_install(tmp_path, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "wandb", None)  # as if not installed
    from recipe.tracking import open_tracker

    with pytest.raises(ImportError, match=r"pip install 'marl-recipe\[wandb\]'"):
        open_tracker(RunConfig(**TINY, tracking="wandb", tracking_dir=str(tmp_path)))
