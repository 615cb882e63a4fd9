"""A tier built by several processes is the tier built by one, bit for bit (recipe/data/parallel.py):
tiers.json's checksums stay valid whatever `recipe data build --workers` is."""

from __future__ import annotations

import pytest

from recipe.data import parallel
from recipe.data.build import build
from recipe.data.store import load_meta
from recipe.tasks import get_task


def _checksum(tmp_path, monkeypatch, task: str, quality: str, size: int, workers: int) -> str:
    monkeypatch.setenv("RECIPE_DATA_DIR", str(tmp_path / f"w{workers}"))
    return load_meta(build(task, quality, get_task(task).make_env, size=size, workers=workers))["checksum"]


@pytest.mark.parametrize(
    "task, quality, size",
    [
        ("3hopper", "medium", 3000),  # every episode ends early: every speculative episode is wrong, dropped and run again
        ("2ant", "medium_replay", 4000),  # random warm-up in the build's process, then policies in the workers: one noise stream
    ],
)
def test_a_tier_built_by_several_processes_is_the_tier_built_by_one(tmp_path, monkeypatch, task, quality, size):
    segments, real = [], parallel.EpisodePool.segment

    def spy(self, *args, **kwargs):
        segments.append(real(self, *args, **kwargs))
        return segments[-1]

    alone = _checksum(tmp_path, monkeypatch, task, quality, size, workers=1)
    monkeypatch.setattr(parallel.EpisodePool, "segment", spy)
    assert _checksum(tmp_path, monkeypatch, task, quality, size, workers=2) == alone
    assert segments and sum(len(s) for s in segments) >= 2  # the workers did roll the episodes out
    assert _checksum(tmp_path, monkeypatch, task, quality, size, workers=3) == alone  # deeper speculation than the cores


def test_discrete_and_scripted_tiers_stay_in_the_builds_process(tmp_path, monkeypatch):
    monkeypatch.setattr(parallel.EpisodePool, "__init__", lambda *a, **k: pytest.fail("a pool for a tier it cannot build"))
    assert _checksum(tmp_path, monkeypatch, "simple_spread_discrete", "expert", 300, workers=2)
