"""A run's identity includes its data (issue 26): a stored run is done only against the dataset
content it trained on. A tier whose version moved, or a dataset folder whose files changed, makes
its runs `stale` in plan and status with the reason; `sweep run` stops rather than mix two
datasets under one name, and retrains them with `--rerun-stale`; the report draws runs on
different contents of one dataset name apart."""

import json
import os
import signal
import subprocess

import pytest

from analysis.report import render_report
from analysis.results import load, split_by_content
from recipe import tasks as tasks_module
from recipe.cli import main
from recipe.data import build as build_module
from recipe.data.identity import Content, content_key
from recipe.data.store import load_meta
from tests.test_datasets import policy_root  # noqa: F401 (a fixture: a private tiers.json and cache)
from tests.test_train import _recipe

SPEC = """
name: identity
fixed: {task: simple_spread, dataset: DATASET, num_updates: 8, log_every: 4, eval_every: 8, eval_episodes: 1,
        hidden_dim: 16, hidden_layers: 1, batch_sequences: 4, sequence_length: 4, mixer_embed_dim: 8, hypernet_hidden_dim: 16}
seeds: SEEDS
"""


@pytest.fixture
def sigterm_kept(policy_root, monkeypatch):  # noqa: F811
    """`sweep run` makes SIGTERM a Ctrl-C; the test process gets its own handler back. Tasks are
    made again, with the private tiers.json (the fixture made one before writing it)."""
    monkeypatch.setattr(tasks_module, "_CACHE", {})
    previous = signal.getsignal(signal.SIGTERM)
    yield
    signal.signal(signal.SIGTERM, previous)


def _spec(tmp_path, dataset: str, seeds, name: str = "identity.yaml"):
    path = tmp_path / name
    path.write_text(SPEC.replace("DATASET", dataset).replace("SEEDS", json.dumps(seeds)))
    return str(path)


def _sweep(capsys, command: str, spec: str, store, *extra: str) -> tuple[int, dict | None, str]:
    flags = ["--executor", "serial", "--no-progress"] if command == "run" else ["--json"]
    code = main(["sweep", command, spec, "--results", str(store), *flags, *extra])
    out, err = capsys.readouterr()
    lines = out.strip().splitlines()
    return code, (json.loads(lines[-1]) if lines else None), err


def _bump_version(policy_root) -> None:  # noqa: F811
    tiers_file = policy_root / "simple_spread" / "tiers.json"
    tiers = json.loads(tiers_file.read_text())
    tiers["version"] = tiers.get("version", 1) + 1
    tiers_file.write_text(json.dumps(tiers))


def test_a_tier_version_bump_makes_runs_stale_and_rerun_stale_retrains_them(policy_root, tmp_path, capsys, sigterm_kept):  # noqa: F811
    store = tmp_path / "store"
    two = _spec(tmp_path, "expert", [0, 1])
    assert _sweep(capsys, "run", two, store)[0] == 0
    _bump_version(policy_root)  # a changed behaviour noise, say: the tier is other data now
    _, plan, err = _sweep(capsys, "plan", two, store)
    assert (plan["done"], plan["stale"]) == (0, 2)
    assert plan["stale_reasons"] == {"simple_spread/expert: tier version 1 -> 2": 2}
    _, status, _ = _sweep(capsys, "status", two, store)
    assert status["stale"] == 2 and status["matrix"]["seed"]["0"]["done"] == 0

    three = _spec(tmp_path, "expert", [0, 1, 2])
    code, _, err = _sweep(capsys, "run", three, store)
    assert code == 2 and "tier version 1 -> 2" in err and "--rerun-stale" in err
    assert len(load(store).runs) == 2  # it stopped before training anything: no v2 seed beside two v1 seeds
    code, summary, _ = _sweep(capsys, "run", three, store, "--rerun-stale")
    assert code == 0 and summary["ran"] == 3 and (summary["done"], summary["stale"]) == (3, 0)
    runs = load(store).runs
    assert len(runs) == 3 and set(runs["dataset_version"]) == {"2"} and runs["dataset_content"].str.startswith("v2 ").all()


def test_a_report_draws_two_contents_of_one_dataset_name_apart(policy_root, tmp_path, capsys, sigterm_kept):  # noqa: F811
    """The issue's case: two seeds on v1, a seed added after the bump trains on v2."""
    store = tmp_path / "store"
    assert _sweep(capsys, "run", _spec(tmp_path, "expert", [0, 1]), store)[0] == 0
    _bump_version(policy_root)
    assert _sweep(capsys, "run", _spec(tmp_path, "expert", [2], "added.yaml"), store)[0] == 0  # nothing stale in this spec
    runs, notes = split_by_content(load(store).runs)
    v1, v2 = sorted(runs["dataset_content"].unique())  # no recorded builds in this tiers.json: version and checksum
    assert v1.startswith("v1 ") and v2.startswith("v2 ")
    assert sorted(runs["dataset"]) == [f"expert [{v1}]", f"expert [{v1}]", f"expert [{v2}]"]
    assert notes == [f"simple_spread/expert: runs trained on 2 different datasets ({v1}: 2 runs, {v2}: 1 runs), drawn apart"]
    render_report(store, tmp_path / "report")
    page = (tmp_path / "report" / "index.html").read_text()
    assert "id='datasets-split'" in page and f"expert [{v2}]" in page


@pytest.mark.slow  # real processes: a build, two subsamples, a sweep (~15 s on the AVX2 EPYC)
def test_a_dataset_folder_whose_files_changed_is_stale_by_checksum(tmp_path, monkeypatch):
    """Real processes, a dataset given by path: rewritten in place with other transitions."""
    data = tmp_path / "data"
    monkeypatch.setenv("RECIPE_DATA_DIR", str(tmp_path / "cache"))
    env = {**os.environ, "OMP_NUM_THREADS": "1"}

    def recipe(*args: str, check: bool = True) -> subprocess.CompletedProcess:
        return subprocess.run([*_recipe(), *args], capture_output=True, text=True, timeout=600, env=env, check=check)

    source = str(build_module.dataset_path("simple_spread", "expert", 400))
    recipe("data", "build", "simple_spread", "expert", "--size", "400")
    recipe("data", "subsample", source, "--transitions", "200", "--seed", "0", "--out", str(data))
    spec, store = _spec(tmp_path, str(data), [0]), tmp_path / "store"
    assert recipe("sweep", "run", spec, "--results", str(store), "--executor", "serial", "--no-progress").returncode == 0
    before = load_meta(data)["checksum"]
    recipe("data", "subsample", source, "--transitions", "200", "--seed", "1", "--out", str(tmp_path / "other"))
    os.replace(data, tmp_path / "old")
    os.replace(tmp_path / "other", data)
    after = load_meta(data)["checksum"]
    assert after != before
    plan = json.loads(recipe("sweep", "plan", spec, "--results", str(store), "--json").stdout.strip().splitlines()[-1])
    assert plan["stale"] == 1 and plan["stale_reasons"] == {f"simple_spread/{data}: checksum {before[:12]} -> {after[:12]}": 1}
    stopped = recipe("sweep", "run", spec, "--results", str(store), "--executor", "serial", "--no-progress", check=False)
    assert stopped.returncode == 2 and f"checksum {before[:12]} -> {after[:12]}" in stopped.stderr


def test_builds_recorded_for_one_tier_version_are_one_content():
    """tiers.json records a version's builds on other library versions (last bits differ): the same data."""
    now = Content(version="2", builds=frozenset({"aaa", "bbb"}), checksum="bbb")
    assert now.change("2", "aaa") == "" and now.change("2", "bbb") == ""
    assert now.change("1", "aaa") == "tier version 1 -> 2"
    assert now.change("2", "ccc") == "checksum ccc -> bbb"
    assert Content().change("1", "ccc") == ""  # nothing known here (an OG-MARL vault, a tier not built yet): unchanged
    recorded = build_module.tiers_of("6halfcheetah")
    medium = build_module._recorded(recorded["checksums"]["medium"])[0]
    assert content_key("6halfcheetah", "", medium) == f"v{recorded['version']}"
    assert content_key("6halfcheetah", "2", "f00dfeed" * 8) == "v2 f00dfeed"
