"""A grid's cached plan (sweeps/run_table.py): status, plan and a finished store's resume read it and
answer exactly as an expansion does (neither imports torch); a changed spec, changed code or a cut file is
expanded again; a bound is still checked."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from analysis.synthetic import write_synthetic_store
from sweeps.expand import expand
from sweeps.run_table import cache_key, folder
from sweeps.spec import load_spec

SPEC = """name: cached
fixed: {task: two_step_game, num_updates: 20, log_every: 10, eval_every: 20, eval_episodes: 1}
grid:
  decomposition: [vdn, mix]
  value_learning: [td, iql]
  expectile: [0.7, 0.9]
seeds: 3
"""
# a status run in its own process, saying which of the trainer's modules it imported
STATUS = (
    "import json, sys; from recipe.cli import main; code = main(sys.argv[1:]); "
    "print(json.dumps({'exit': code, 'torch': 'torch' in sys.modules, 'config': 'recipe.config' in sys.modules}), file=sys.stderr)"
)


def _cli(args: list[str], cache: Path | str, code: str = STATUS) -> tuple[str, dict]:
    env = {**os.environ, "RECIPE_PLAN_CACHE": str(cache)}
    proc = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, env=env, check=False)
    return proc.stdout, json.loads(proc.stderr.strip().splitlines()[-1])


@pytest.fixture
def study(tmp_path):
    """The spec, and a store holding all its runs but the last two (one of them failed)."""
    spec = tmp_path / "cached.yaml"
    spec.write_text(SPEC)
    runs = expand(load_spec(spec))
    write_synthetic_store(tmp_path / "store", runs[:-2], lambda c: 0.5, status=lambda c: "failed" if c is runs[-3] else "ok")
    return spec, tmp_path / "store"


def test_status_and_plan_from_a_cached_plan_are_an_expansions_without_torch(study, tmp_path):
    spec, store = study
    cache = tmp_path / "plans"
    said = {}
    for command in ("status", "plan"):
        args = ["sweep", command, str(spec), "--results", str(store), "--json"]
        expanded, first = _cli(args, "off")
        missed, _ = _cli(args, cache)  # expands, and keeps the plan
        cached, hit = _cli(args, cache)
        said[command] = [{k: v for k, v in json.loads(out).items() if k != "plan_seconds"} for out in (expanded, missed, cached)]
        assert said[command][0] == said[command][1] == said[command][2]
        # neither imports torch, expanding or not; status reads not even the run config from a kept
        # plan (plan's dataset notes ask the tasks, and so the config)
        assert not (first["torch"] or hit["torch"]) and first["config"] and (command == "plan" or not hit["config"]), hit
    status = said["status"][0]
    assert status["total"] == 18 and status["done"] == 15 and status["failed"] == 1 and status["missing"] == 2
    assert said["plan"][0]["counts"]["decomposition"] == {"vdn": 9, "mix": 9}
    assert len(list(cache.glob("*.arrow"))) == 1


def test_a_changed_spec_a_cut_file_and_a_tighter_bound(study, tmp_path):
    spec, store = study
    cache = tmp_path / "plans"
    args = ["sweep", "status", str(spec), "--results", str(store), "--json"]
    _cli(args, cache)
    [kept] = cache.glob("*.arrow")
    kept.write_bytes(kept.read_bytes()[:100])  # cut short: expanded again and written anew
    out, meta = _cli(args, cache)
    assert json.loads(out)["done"] == 15 and meta["config"] and len(kept.read_bytes()) > 100
    spec.write_text(SPEC.replace("seeds: 3", "seeds: 4"))  # another text: another plan
    out, _ = _cli(args, cache)
    assert json.loads(out)["total"] == 24 and len(list(cache.glob("*.arrow"))) == 2
    proc = subprocess.run(
        [sys.executable, "-m", "recipe.cli", *args, "--max-runs", "10"],
        capture_output=True,
        text=True,
        env={**os.environ, "RECIPE_PLAN_CACHE": str(cache)},
        check=False,
    )
    assert proc.returncode == 2 and "more than --max-runs 10" in proc.stderr  # the cached plan knows its bound


def test_the_key_covers_option_plugins_and_trusts_no_option_registered_from_elsewhere(tmp_path, monkeypatch):
    spec = tmp_path / "cached.yaml"
    spec.write_text(SPEC)
    monkeypatch.setenv("RECIPE_PLAN_CACHE", str(tmp_path / "plans"))
    plain = cache_key(str(spec))
    plugin = tmp_path / "plan_cache_plugin.py"
    plugin.write_text("X = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("RECIPE_OPTIONS", "plan_cache_plugin")
    with_plugin = cache_key(str(spec))
    plugin.write_text("X = 2\n")
    assert len({plain, with_plugin, cache_key(str(spec))}) == 3  # the plugin's code is in the key
    monkeypatch.delenv("RECIPE_OPTIONS")
    assert cache_key(str(spec)) == plain and folder() == tmp_path / "plans"

    from recipe.decompose.vdn import VDN
    from recipe.options import DECOMPOSITIONS

    class Toy(VDN):  # registered here, from a test: code the key does not cover
        name, label, colour = "toy_for_the_plan_cache", "Toy", "#123456"

    DECOMPOSITIONS.register(Toy)
    try:
        assert cache_key(str(spec)) is None
    finally:
        DECOMPOSITIONS.unregister(Toy.name)
    monkeypatch.setenv("RECIPE_PLAN_CACHE", "off")
    assert cache_key(str(spec)) is None


def test_resume_reads_the_cached_plan_and_trains_only_what_is_missing(study, tmp_path):
    spec, store = study
    cache = tmp_path / "plans"
    args = ["sweep", "run", str(spec), "--results", str(store), "--executor", "serial", "--no-progress"]
    _cli(["sweep", "status", str(spec), "--results", str(store), "--json"], cache)  # the plan is cached
    _, meta = _cli(args, cache)
    assert meta["exit"] == 3  # the failed run stays failed (no --retry-failed); the two missing ones trained
    out, _ = _cli(["sweep", "status", str(spec), "--results", str(store), "--json"], cache)
    status = json.loads(out)
    assert status["done"] == 17 and status["missing"] == 0 and status["failed"] == 1
    _, again = _cli(args, cache)  # nothing left to train: answered from the cached plan, without torch
    assert again["exit"] == 3 and not again["torch"], again
