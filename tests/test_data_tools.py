"""`recipe data stats / subsample / combine` on real datasets: a built tier of simple_spread (from a
real behaviour policy in the real environment) and an OMAR-layout vault written in flashbax's format."""

import json
import subprocess

import numpy as np
import pytest

from recipe.data.steps import steps_checksum
from recipe.data.store import load_dataset
from recipe.data.vault import write_vault
from recipe.datatools import tools
from recipe.envs.omar import OmarSpread
from tests.test_datasets import policy_root  # noqa: F401  (the fixture: a private simple_spread tier)
from tests.test_paper_layouts import _episodes, omar_leaves
from tests.test_train import _recipe


def _cli(*args: str, data_dir) -> subprocess.CompletedProcess:
    env = {**__import__("os").environ, "RECIPE_DATA_DIR": str(data_dir)}
    return subprocess.run([*_recipe(), "data", *args], capture_output=True, text=True, timeout=300, env=env)


@pytest.fixture
def vault(tmp_path):
    """An OMAR-layout vault of simple_spread: 2 rows of 5 uniform-random 25-step episodes."""
    env = OmarSpread()
    path = write_vault(tmp_path / "spread.vlt" / "Random", omar_leaves([_episodes(env, 5, None, seed=s) for s in (1, 2)]))
    env.close()
    return path


def test_stats_of_a_built_tier_and_of_a_vault(policy_root, tmp_path, vault):  # noqa: F811
    from recipe.data import build as build_module
    from recipe.tasks import get_task

    path = build_module.build("simple_spread", "expert", get_task("simple_spread").make_env)
    steps, meta = load_dataset(path)
    summary = tools.stats(steps, discrete=False)
    returns = steps["rewards"].mean(-1).reshape(6, 25).sum(-1)
    assert summary["episode_return"]["count"] == 6 and summary["episode_return"]["mean"] == pytest.approx(returns.mean(), rel=1e-5)
    assert summary["episode_return"]["median"] == pytest.approx(np.median(returns), rel=1e-5)
    assert summary["episode_length"]["min"] == summary["episode_length"]["max"] == 25
    assert len(summary["actions_per_agent"]) == 3 and summary["actions_per_agent"][0]["std"] > 0
    figure = tmp_path / "stats.png"
    proc = _cli("stats", str(vault), "--task", "simple_spread", "--figure", str(figure), "--json", data_dir=tmp_path)
    assert proc.returncode == 0, proc.stderr
    info = json.loads(proc.stdout.strip().splitlines()[-1])
    assert info["episode_return"]["count"] == 10 and info["transitions"] == 250 and figure.stat().st_size > 10_000
    text = _cli("stats", str(vault), "--task", "simple_spread", data_dir=tmp_path).stdout
    assert "episode_return: 10 episodes, mean" in text and "agent 2:" in text


def test_subsample_by_size_and_by_return_keeps_whole_episodes_and_provenance(tmp_path, vault):
    steps, _ = tools.open_steps(str(vault))
    _, _, returns = tools.episodes(steps)
    top = tools.subsample(steps, n_episodes=3, by_return="top")
    assert sorted(tools.episodes(top)[2]) == pytest.approx(sorted(returns)[-3:])
    bottom = tools.subsample(steps, transitions=60, by_return="bottom")  # 60 transitions: three whole 25-step episodes
    assert len(bottom["rewards"]) == 75 and sorted(tools.episodes(bottom)[2]) == pytest.approx(sorted(returns)[:3])
    a, b = (tools.subsample(steps, n_episodes=4, seed=s) for s in (0, 0))
    assert steps_checksum(a) == steps_checksum(b)  # seeded
    like = tools.subsample(steps, n_episodes=5, by_return="like", like=np.sort(returns)[-4:])
    assert np.mean(tools.episodes(like)[2]) > np.mean(returns)  # drawn toward the target's (high) returns
    with pytest.raises(ValueError, match="--episodes: 50 asked, the dataset has 10 finished episodes"):
        tools.subsample(steps, n_episodes=50)
    out = tmp_path / "small"
    args = ("--episodes", "4", "--by-return", "top", "--task", "simple_spread")
    proc = _cli("subsample", str(vault), "--out", str(out), *args, data_dir=tmp_path)
    assert proc.returncode == 0, proc.stderr
    small, meta = load_dataset(out)
    assert meta["episodes"] == 4 and meta["source"] == "marl-recipe data subsample" and meta["subsample"]["by_return"] == "top"
    from recipe.tasks import get_task

    as_read = tools.open_steps(str(vault), get_task("simple_spread").resolve("auto", str(vault)))[0]  # its layout's ends
    assert as_read["truncated"].sum() == 10 and steps["terminated"].sum() == 10  # OMAR's time-limit terminals, read as such
    assert meta["sources"][0]["name"] == str(vault) and meta["sources"][0]["checksum"] == steps_checksum(as_read)
    bad = _cli("subsample", str(vault), "--out", str(tmp_path / "x"), "--episodes", "99", data_dir=tmp_path)
    assert bad.returncode == 2 and "--episodes: 99 asked" in bad.stderr and not (tmp_path / "x").exists()


def test_combine_concatenates_finished_episodes_of_vaults_and_our_folders(tmp_path, vault):
    steps, _ = tools.open_steps(str(vault))
    first = tmp_path / "first"
    assert _cli("subsample", str(vault), "--out", str(first), "--episodes", "2", data_dir=tmp_path).returncode == 0
    out = tmp_path / "both"
    proc = _cli("combine", str(first), str(vault), "--out", str(out), data_dir=tmp_path)
    assert proc.returncode == 0, proc.stderr
    both, meta = load_dataset(out)
    assert meta["episodes"] == 12 and len(both["rewards"]) == 300
    assert [s["name"] for s in meta["sources"]] == [str(first), str(vault)]
    assert np.array_equal(both["obs"][50:], steps["obs"])
    unfinished = {k: v[:-5] for k, v in steps.items()}  # the last episode cut: it must not run into the next part
    combined, dropped = tools.combine([unfinished, steps])
    assert dropped == [20, 0] and len(combined["rewards"]) == 225 + 250
    wrong = {**steps, "obs": steps["obs"][..., :5]}
    with pytest.raises(ValueError, match=r"combine: dataset 2 does not match dataset 1: obs \(3, 5\) vs \(3, 18\)"):
        tools.combine([steps, wrong])
