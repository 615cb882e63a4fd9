"""A task is a registration (issue 39): a named task on an existing adapter is one declaration (no
factory edit), and `recipe data record` records a task with only a random tier, writing tiers.json
once at the end, so that a failed build leaves it as it was."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from recipe import tasks as tasks_module
from recipe.data import build as builder
from recipe.data import meta as data_meta
from recipe.tasks import declare_mamujoco, get_task, task_names

ROOT = Path(__file__).resolve().parents[1]


def test_a_plugin_declares_a_named_task_that_trains_online(tmp_path):
    env = {**os.environ, "RECIPE_OPTIONS": "tests.task_plugin", "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    info = subprocess.run([sys.executable, "-m", "recipe.cli", "env", "info", "2walker", "--json"], cwd=ROOT, env=env, capture_output=True)
    assert info.returncode == 0, info.stderr[-2000:]
    assert json.loads(info.stdout.splitlines()[-1])["agents"] == 2
    run = ["train", "--no-progress", "--json", "task=2walker", "mode=online", "num_updates=20", "learning_starts=10", "log_every=10"]
    run += ["eval_every=20", "eval_episodes=1", "hidden_dim=16"]
    proc = subprocess.run([sys.executable, "-m", "recipe.cli", *run], cwd=ROOT, env=env, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-2000:]
    summary = json.loads(proc.stdout.splitlines()[-1])
    assert summary["status"] == "ok" and summary["provenance"]["env_layout"] == "mamujoco_v1"


def test_a_declaration_may_not_take_another_tasks_name_or_an_ad_hoc_form():
    with pytest.raises(ValueError, match="'2ant' is already a task"):
        declare_mamujoco("2ant", "Walker2d", "2x3")
    with pytest.raises(ValueError, match="a plain word"):
        declare_mamujoco("mamujoco:Walker2d:2x3", "Walker2d", "2x3")
    declare_mamujoco("2ant", "Ant", "2x4")  # the same declaration again (a module imported twice): no clash
    assert "2ant" in task_names() and get_task("2ant").layouts[1].name == "omiga"


def _tiers(root: Path, tiers: dict) -> Path:
    file = root / "3hopper" / "tiers.json"
    file.parent.mkdir(parents=True)
    file.write_text(json.dumps({"tiers": tiers}, indent=1))
    return file


def test_record_takes_a_task_with_only_a_random_tier(tmp_path, monkeypatch):
    monkeypatch.setenv("RECIPE_DATA_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(data_meta, "POLICY_ROOT", tmp_path / "policies")
    monkeypatch.setattr(tasks_module, "_CACHE", {})  # a task made here reads these tiers: none may leak out
    file = _tiers(tmp_path / "policies", {"random": {"policies": ["random"], "episodes": 2, "noise": 0.0}})
    spec = builder.record("3hopper", get_task("3hopper").make_env)
    assert set(spec["checksums"]) == {"random"} and "reference" not in spec  # the paper's rule needs medium_replay and expert
    assert json.loads(file.read_text())["checksums"] == spec["checksums"]


def test_a_record_whose_build_fails_rewrites_nothing(tmp_path, monkeypatch):
    monkeypatch.setenv("RECIPE_DATA_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(data_meta, "POLICY_ROOT", tmp_path / "policies")
    monkeypatch.setattr(tasks_module, "_CACHE", {})  # a task made here reads these tiers: none may leak out
    tiers = {
        "random": {"policies": ["random"], "episodes": 1, "noise": 0.0},
        "expert": {"policies": ["actor_gone.pt"], "episodes": 1, "noise": 0.1},
    }
    file = _tiers(tmp_path / "policies", tiers)
    spec = json.loads(file.read_text()) | {"reference": {"min": 1.0, "max": 2.0}, "checksums": {"random": "abc"}}
    file.write_text(json.dumps(spec))
    before = file.read_bytes()
    with pytest.raises(Exception, match="actor_gone"):
        builder.record("3hopper", get_task("3hopper").make_env)
    assert file.read_bytes() == before
