"""Options own their parameters (issue 27): an option from outside the package (tests/options_plugin.py,
named in $RECIPE_OPTIONS) declares its params, and that one declaration makes the RunConfig field
(with its bounds and --help line), keeps it out of other runs' ids, lets it differ inside one pack,
and makes the figures select over it. An extraction that reads no alpha plans one run for a grid over
alpha. Real processes: `recipe train`, `recipe sweep plan / run`, `recipe report`."""

import json
import os
import subprocess
from pathlib import Path

import pytest

from recipe.config import RunConfig, flagged
from recipe.options import AXES, Option, Param
from tests.test_train import _recipe

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "RECIPE_OPTIONS": "tests.options_plugin", "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
SPEC = """
name: plugin
fixed: {task: two_step_game, num_updates: 200, log_every: 100, eval_every: 100, hidden_dim: 16, batch_sequences: 4, sequence_length: 5}
grid:
  decomposition: [mix, vdn]
  value_learning: [qiql]
  quantile: [0.6, 0.8]
  extraction: [bc]
  alpha: [0.1, 1.0]
seeds: 2
pack: 4
"""


def _recipe_run(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run([*_recipe(), *args], capture_output=True, text=True, timeout=600, env=ENV, cwd=ROOT, check=check)


def _last_json(proc: subprocess.CompletedProcess) -> dict:
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.slow  # ~25-30 s on an AVX2 core: in .ci/run's `pytest -m slow`, out of the default suite
def test_a_plugin_option_goes_through_train_sweep_and_report(tmp_path):
    run = _last_json(
        _recipe_run("train", "value_learning=qiql", "quantile=0.8", "extraction=bc", "num_updates=20", "eval_every=20", "--json")
    )  # noqa: E501
    assert run["status"] == "ok" and "v_loss" in run
    refused = _recipe_run("train", "value_learning=qiql", "quantile=1.5", check=False)
    assert refused.returncode == 2 and "quantile" in refused.stderr and "less than 1" in refused.stderr
    assert "quantile (default 0.7): Quantile of the dataset actions' Q" in _recipe_run("train", "--help").stdout

    spec, store = tmp_path / "plugin.yaml", tmp_path / "store"
    spec.write_text(SPEC)
    plan = _last_json(_recipe_run("sweep", "plan", str(spec), "--results", str(store), "--json"))
    assert plan["total"] == 8 and plan["counts"]["alpha"] == {"1.0": 8}  # 2 x 2 quantiles x 2 seeds: bc reads no alpha
    done = _last_json(_recipe_run("sweep", "run", str(spec), "--results", str(store), "--executor", "serial", "--no-progress"))
    assert (done["ok"], done["done"]) == (8, 8)
    import pandas as pd

    rows = pd.read_parquet(store / "runs")
    assert set(rows["pack_size"]) == {4}  # quantiles and seeds of one decomposition train as one pack
    assert sorted(rows["quantile"].unique()) == [0.6, 0.8] and set(rows["alpha"]) == {1.0}
    report = _last_json(_recipe_run("report", str(store), "--spec", str(spec), "--out", str(tmp_path / "report")))
    assert "main" in report["rendered"] and "learning_curves" in report["rendered"], report
    page = (tmp_path / "report" / "index.html").read_text()
    assert "Quantile IQL" in page or "qiql" in page


REMEDY_SPEC = """
name: remedy
fixed: {task: two_step_game, num_updates: 200, log_every: 100, eval_every: 100, hidden_dim: 16, batch_sequences: 4, sequence_length: 5}
grid:
  normalization: [svn, target_scale]
  extraction: [brac, awr]
seeds: 2
"""


@pytest.mark.slow  # 4 subprocesses and a sweep: ~35 s on the AVX2 kind
def test_a_normalization_remedy_from_one_file_reaches_the_critic_and_both_extractions(tmp_path):
    for extraction in ("brac", "awr"):
        settings = ["normalization=target_scale", f"extraction={extraction}", "num_updates=20", "log_every=10"]
        run = _last_json(_recipe_run("train", *settings, "--json"))
        assert run["status"] == "ok" and run["target_scale"] > 0  # its critic hook ran
    spec, store = tmp_path / "remedy.yaml", tmp_path / "store"
    spec.write_text(REMEDY_SPEC)
    done = _last_json(_recipe_run("sweep", "run", str(spec), "--results", str(store), "--executor", "serial", "--no-progress"))
    assert done["done"] == 8
    report = _last_json(_recipe_run("report", str(store), "--spec", str(spec), "--out", str(tmp_path / "report")))
    assert "main" in report["rendered"] and "learning_curves" in report["rendered"], report
    assert "target-scale remedy" in (tmp_path / "report" / "index.html").read_text()


def test_declared_params_drive_the_config_ids_packs_and_selection():
    """The package's own options declare theirs the same way, and every stored run id stays (test_task_defaults)."""
    from analysis.scores import COMPARISONS, HYPERPARAMETERS
    from recipe.options import params
    from recipe.packed import MEMBER_FIELDS

    declared = params()  # whatever is registered (plugins too): the lists follow the declarations
    assert set(HYPERPARAMETERS) == {"alpha"} | {f for f, (p, _) in declared.items() if p.tunable}
    assert {"alpha", "expectile"} <= set(HYPERPARAMETERS)
    assert set(MEMBER_FIELDS) == {"seed", "alpha"} | {f for f, (p, _) in declared.items() if p.per_member} and MEMBER_FIELDS[0] == "seed"
    assert flagged("shared") == ("alpha",)
    assert ("value_learning", "td", "iql") in COMPARISONS and ("decomposition", "mix", "vdn") in COMPARISONS
    field = RunConfig.model_fields["expectile"]
    assert field.default == 0.7 and "Applies only to value_learning=iql" in field.description
    # a shared field no chosen option reads takes its default: one run, whatever the grid gives it
    omiga = dict(task="two_step_game", value_learning="omiga", extraction="omiga")
    assert RunConfig(**omiga, alpha=0.3).alpha == 1.0 and RunConfig(**omiga, alpha=0.3).run_id() == RunConfig(**omiga).run_id()
    assert RunConfig(task="two_step_game", alpha=0.3).run_id() != RunConfig(task="two_step_game").run_id()  # brac reads it
    for registry in AXES.values():
        for option in registry.options():
            assert all(isinstance(p, Param) for p in option.params) and issubclass(option, Option)


def test_two_options_declaring_one_param_differently_are_refused(monkeypatch):
    from recipe.options import VALUE_LEARNING, params
    from recipe.value.td import TD

    class Clash(TD):
        name = "clash"
        params = (Param("expectile", 0.5, "not IQL's"),)

    VALUE_LEARNING.register(Clash)
    try:
        with pytest.raises(TypeError, match="declare the param 'expectile' differently"):
            params()
    finally:
        VALUE_LEARNING.unregister("clash")


def test_the_didactic_study_takes_any_registered_value_learning(capsys):
    from recipe.cli import main

    assert main(["didactic", "--value-learning", "nope", "--seeds", "1", "--no-progress"]) == 2
    from recipe.options import VALUE_LEARNING

    assert f"unknown option 'nope'; allowed: {', '.join(VALUE_LEARNING.names())}" in capsys.readouterr().err


def test_every_task_is_in_the_readme_task_table_and_in_run_configs_help():
    """The task list is task_names() (recipe/tasks.py's factories); the README's table is checked against it."""
    from recipe.tasks import task_names

    readme = (ROOT / "README.md").read_text()
    table = readme[readme.index("## Tasks and modes") :].split("\n\n")[1]
    missing = [name for name in task_names() if f"`{name.split(':')[0]}" not in table]
    assert not missing, f"README's task table lacks {missing}"
    assert all(name in RunConfig.model_fields["task"].description for name in task_names())
