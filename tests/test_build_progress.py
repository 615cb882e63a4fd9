"""Say what is happening (issue 29): a dataset build, which can take minutes and whose bar is off
when stderr is not a terminal, first prints one line with its size and, from the second build of a
tier on this machine, how long it takes here."""

from __future__ import annotations

import json

from recipe.data.build import build
from recipe.tasks import get_task


def test_a_build_says_what_it_builds_and_how_long_it_took_last_time(tmp_path, monkeypatch, capfd):
    monkeypatch.setenv("RECIPE_DATA_DIR", str(tmp_path))
    make_env = get_task("simple_spread_discrete").make_env
    build("simple_spread_discrete", "expert", make_env, size=200)
    first = capfd.readouterr().err
    assert "building simple_spread_discrete/expert: 200 transitions\n" in first  # no estimate yet
    speeds = json.loads((tmp_path / "build_speeds.json").read_text())
    assert speeds["simple_spread_discrete/expert"] > 0
    build("simple_spread_discrete", "expert", make_env, size=200)  # cached: nothing to say
    assert "building" not in capfd.readouterr().err
    build("simple_spread_discrete", "expert", make_env, size=200, force=True)
    assert "building simple_spread_discrete/expert: 200 transitions, about 1 min (as the last build here)" in capfd.readouterr().err


def test_a_sweep_builds_its_missing_tiers_first_and_its_bar_counts_every_run(tmp_path, monkeypatch, capfd):
    from analysis.study import load_study
    from jobs.driver import unbuilt_tiers
    from recipe.cli import main

    monkeypatch.setenv("RECIPE_DATA_DIR", str(tmp_path / "cache"))
    spec = tmp_path / "s.yaml"
    spec.write_text(
        "name: s\nfixed: {task: simple_spread_discrete, dataset: expert, dataset_size: 300, num_updates: 20, log_every: 10,"
        " eval_every: 20, eval_episodes: 1, hidden_dim: 16}\ngrid: {decomposition: [vdn, dec]}\nseeds: 1\n"
    )
    runs = load_study(str(spec), str(tmp_path / "store"))[1]
    assert unbuilt_tiers(runs) == [("simple_spread_discrete", "expert", 300)]
    assert main(["sweep", "run", str(spec), "--results", str(tmp_path / "store"), "--executor", "serial"]) == 0
    err = capfd.readouterr().err
    said = err.index("dataset 1 of 1 this study needs and this machine lacks: building simple_spread_discrete/expert: 300")
    assert said < err.index("2/2")  # built before the first run, not inside it
    final = [line for line in err.replace("\r", "\n").splitlines() if "2/2" in line][-1]
    assert "done=2" in final and "running=0" in final, final  # the counts are those of the bar's own position
    assert unbuilt_tiers(runs) == []


def test_a_tier_builds_on_fast_steps_to_the_same_checksum(tmp_path, monkeypatch):
    # MA-MuJoCo builds step the body through evaluation's index maps (faster: README, Speed); the episodes,
    # and so tiers.json's checksums, are those of gymnasium-robotics' own step.
    from unittest import mock

    from recipe.data.store import load_meta
    from recipe.envs.mamujoco import MaMuJoCo

    enabled, real = [], MaMuJoCo.enable_fast_steps

    def spy(env):
        enabled.append(real(env))
        return enabled[-1]

    sums = []
    for name, fast in (("fast", spy), ("plain", lambda env: False)):
        monkeypatch.setenv("RECIPE_DATA_DIR", str(tmp_path / name))
        with mock.patch.object(MaMuJoCo, "enable_fast_steps", fast):
            sums.append(load_meta(build("3hopper", "medium", get_task("3hopper").make_env, size=1500))["checksum"])
    assert enabled == [True] and sums[0] == sums[1]
