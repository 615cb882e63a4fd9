"""An option is a torch-free declaration and a behaviour that subclasses it (recipe/options.py):
plans, checks and reports read declarations and never import torch; a run gets the behaviour, and
a behaviour that does other than its declaration says (has_local, params, any declared value) is
refused before a run trains on it, naming the option and the value."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import pytest

from analysis.synthetic import write_synthetic_store
from recipe.decompose import DecompositionOption
from recipe.options import ALL, DECOMPOSITIONS, declared_attributes
from sweeps.expand import expand
from sweeps.spec import load_spec

SPEC = """name: declared
fixed: {task: two_step_game, num_updates: 20, log_every: 10, eval_every: 20, eval_episodes: 1}
grid:
  decomposition: [vdn, mix]
  value_learning: [td, iql]
seeds: 2
"""
# a command in its own process, saying whether it imported torch
SAYS_TORCH = (
    "import json, sys; from recipe.cli import main; code = main(sys.argv[1:]); "
    "print(json.dumps({'exit': code, 'torch': 'torch' in sys.modules}), file=sys.stderr)"
)


def test_every_registered_behaviour_is_what_its_declaration_says():
    for axis, registry in ALL.items():
        for name in registry.names():
            declared, behaviour = registry.declared(name), registry[name]
            assert issubclass(behaviour, declared), (axis, name)
            for attribute in declared_attributes(declared):
                assert getattr(behaviour, attribute) == getattr(declared, attribute), (axis, name, attribute)


@pytest.mark.parametrize("command", ["plan", "status", "report"])
def test_plan_status_and_report_import_no_torch(command, tmp_path):
    spec = tmp_path / "declared.yaml"
    spec.write_text(SPEC)
    store = write_synthetic_store(tmp_path / "store", expand(load_spec(spec))[:-1], lambda c: 0.5)
    args = ["report", str(store), "--spec", str(spec)] if command == "report" else ["sweep", command, str(spec), "--results", str(store)]
    env = {**os.environ, "RECIPE_PLAN_CACHE": "off"}  # an expansion: every config built and checked
    proc = subprocess.run([sys.executable, "-c", SAYS_TORCH, *args], capture_output=True, text=True, env=env, check=False)
    said = json.loads(proc.stderr.strip().splitlines()[-1])
    assert said == {"exit": 0, "torch": False}, proc.stderr[-2000:]


@pytest.fixture
def plugin(tmp_path, monkeypatch):
    """A module of behaviours under tmp_path, and a declaration registered for the test."""
    monkeypatch.syspath_prepend(str(tmp_path))
    registered = []

    def declare(name: str, body: str, behaviour: str, **declared):
        (tmp_path / f"{name}_behaviour.py").write_text(textwrap.dedent(body))
        attributes = {"name": name, "label": name, "behaviour": f"{name}_behaviour:{behaviour}", **declared}
        cls = type(name.title(), (DecompositionOption,), attributes)
        DECOMPOSITIONS.register(cls)
        registered.append(name)
        sys.modules.pop(f"{name}_behaviour", None)
        return cls

    yield declare
    for name in registered:
        DECOMPOSITIONS.unregister(name)


PER_AGENT = """
    from recipe.decompose import DECOMPOSITIONS
    from recipe.decompose.base import Decomposition

    class Summed(DECOMPOSITIONS.declared("{name}"), Decomposition):
        def q_values(self, obs, state, actions): ...
        def local(self, obs, state, actions): ...  # per-agent utilities
        def mix_local(self, values, state): ...
"""


def test_a_behaviour_with_per_agent_utilities_its_declaration_denies_is_refused(plugin):
    plugin("denies", PER_AGENT.format(name="denies"), "Summed")  # has_local left False
    with pytest.raises(TypeError, match=r"decomposition=denies: .*has has_local=True, its declaration False"):
        DECOMPOSITIONS["denies"]
    plugin("agrees", PER_AGENT.format(name="agrees"), "Summed", has_local=True)
    assert DECOMPOSITIONS["agrees"].has_local and DECOMPOSITIONS["agrees"].__name__ == "Summed"


def test_a_behaviour_built_on_another_options_takes_none_of_its_declared_values_silently(plugin):
    body = """
        from recipe.decompose import DECOMPOSITIONS
        from recipe.decompose.vdn import VDN

        class Weighted(DECOMPOSITIONS.declared("weighted"), VDN):
            pass
    """
    plugin("weighted", body, "Weighted", has_local=True)  # VDN's order (2) would reach the behaviour, not the figures
    with pytest.raises(TypeError, match=r"decomposition=weighted: .*has order=2, its declaration 100"):
        DECOMPOSITIONS["weighted"]


def test_a_behaviour_that_is_not_its_declarations_or_cannot_be_imported_is_named(plugin):
    plugin("stray", "from recipe.decompose.vdn import VDN as Stray\n", "Stray")
    with pytest.raises(TypeError, match=r"decomposition=stray: its behaviour 'stray_behaviour:Stray' must subclass its declaration"):
        DECOMPOSITIONS["stray"]
    plugin("absent", "X = 1\n", "Nowhere")
    with pytest.raises(ImportError, match=r"decomposition=absent: cannot import its behaviour 'absent_behaviour:Nowhere'"):
        DECOMPOSITIONS["absent"]
    assert DECOMPOSITIONS.declared("absent").name == "absent"  # plans and reports still read it
