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
