"""What a subclass inherits must not promise what it no longer does (issue 27): a mixer that
computes its own Q but inherits its parent's per-agent methods has no per-agent utilities for
OMIGA, and an environment that inherits another's data signature is not checked against it."""

from __future__ import annotations

import pytest

from recipe.config import RunConfig
from recipe.data.offline import random_data
from recipe.datatools.check import check_dataset
from recipe.decompose.mix import Mix
from recipe.envs.mpe import SimpleSpread
from recipe.tasks import Layout, Task


class _Attention(Mix):
    """A mixer with its own Q_tot (here Mix's, reweighted) but Mix's local / mix_local."""

    def q_values(self, obs, state, actions):
        return 2.0 * super().q_values(obs, state, actions)


class _AttentionWithLocal(_Attention):
    def local(self, obs, state, actions):
        q, w = super().local(obs, state, actions)
        return q, 2.0 * w

    def mix_local(self, values, state):
        return 2.0 * super().mix_local(values, state)


def test_a_mixer_inheriting_another_mixers_per_agent_methods_has_none_until_it_defines_them():
    assert Mix.has_local
    assert not _Attention.has_local
    assert _AttentionWithLocal.has_local


def test_omiga_refuses_a_decomposition_without_per_agent_utilities_naming_those_that_have_them():
    with pytest.raises(ValueError, match=r"value_learning: .*mix.*vdn"):
        RunConfig(task="two_step_game", decomposition="cen", value_learning="omiga", extraction="omiga")


class _Renamed(SimpleSpread):
    """Another scenario on mpe2's adapter, whose observations SimpleSpread's signature does not describe."""


def test_data_check_skips_a_signature_the_layout_only_inherits():
    task = Task(name="renamed", layouts=(Layout("renamed", _Renamed, "a subclass of mpe2 simple_spread"),))
    data = random_data(task.spec, 200, seed=0)
    rows = {r["check"]: r for r in check_dataset(task, data)}
    assert rows["signature"]["status"] == "skip" and "none of its own" in rows["signature"]["detail"]
    assert not any(name.startswith("signature: ") for name in rows)

    spread = Task(name="simple_spread", layouts=(Layout("mpe2", SimpleSpread, "mpe2 simple_spread"),))
    checked = {r["check"] for r in check_dataset(spread, random_data(spread.spec, 200, seed=0))}
    assert "signature: silent agents" in checked  # its own signature still runs (random data may fail it)
