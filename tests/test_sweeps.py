"""Study specs: the paper's study expands to exactly 16,384 runs, conditional axes do not
multiply the runs they do not apply to, and malformed specs are refused naming the key."""

import json
import subprocess
from pathlib import Path

import pytest

from sweeps.spec import SpecError, expand, load_spec
from tests.test_train import _recipe

SWEEPS = Path(__file__).parent.parent / "sweeps"


def test_figure_main_is_the_papers_16384_runs_without_any_data():
    runs = expand(load_spec(SWEEPS / "figure_main.yaml"))
    assert len(runs) == 16_384 == len({r.run_id() for r in runs})
    by_vl = {vl: sum(r.value_learning == vl for r in runs) for vl in ("td", "sarsa", "iql")}
    assert by_vl == {"td": 4096, "sarsa": 4096, "iql": 8192}
    assert {r.expectile for r in runs if r.value_learning == "iql"} == {0.7, 0.9}
    assert {(r.task, r.dataset.rsplit("/", 1)[-1]) for r in runs if r.task == "simple_spread"} == {
        ("simple_spread", q) for q in ("Expert", "Medium", "Medium-Replay", "Random")
    }
    assert all(r.num_updates == 500_000 and r.eval_every == 50_000 and r.eval_episodes == 10 for r in runs)


@pytest.mark.parametrize("name", ["didactic", "svn_ablation", "discrete", "offline_to_online", "quick"])
def test_the_other_specs_expand(name):
    runs = expand(load_spec(SWEEPS / f"{name}.yaml"))
    assert runs and len(runs) == len({r.run_id() for r in runs})


def _write(tmp_path, text: str) -> Path:
    path = tmp_path / "spec.yaml"
    path.write_text(text)
    return path


def test_conditional_zip_exclude_and_seeds(tmp_path):
    spec = load_spec(
        _write(
            tmp_path,
            """
name: t
grid: {value_learning: [td, iql], extraction: [brac, awr]}
conditional: [{when: {value_learning: iql}, grid: {expectile: [0.6, 0.8, 0.9]}}]
exclude: [{value_learning: td, extraction: awr}]
seeds: [3, 5]
""",
        )
    )
    runs = expand(spec)
    # td: brac only (awr excluded) = 1; iql: 2 extractions x 3 expectiles = 6; x 2 seeds
    assert len(runs) == (1 + 6) * 2 and {r.seed for r in runs} == {3, 5}


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("name: t\ngird: {alpha: [1]}\n", "unknown key 'gird' (did you mean 'grid'?)"),
        ("name: t\ngrid: {decompostion: [mix]}\n", "grid.decompostion: unknown config key 'decompostion' (did you mean 'decomposition'?)"),
        ("name: t\ngrid: {decomposition: [mix, qmix]}\n", "grid.decomposition[1]: Value error, decomposition: unknown option 'qmix'"),
        ("name: t\ngrid: {alpha: [fast]}\n", "grid.alpha[0]: Input should be a valid number"),
        ("name: t\nfixed: {num_updates: many}\n", "fixed.num_updates: Input should be a valid integer"),
        ("name: t\ngrid: {alpha: []}\n", "grid.alpha: an empty axis leaves no runs"),
        ("name: t\ngrid: {alpha: [1]}\nexclude: [{alpha: 1}]\n", "the grid is empty"),
        # values in `when`, `exclude` and `zip` are checked like the grid's
        ("name: t\nconditional: [{when: {value_learning: iqll}, grid: {expectile: [0.9]}}]\n", "conditional[0].when.value_learning: "),
        (
            "name: t\nexclude: [{decomposition: [mix, qmix]}]\n",
            "exclude[0].decomposition[1]: Value error, decomposition: unknown option 'qmix'",
        ),
        ("name: t\nzip: [[{decomposition: mix}, {decomposition: vdn, alpha: 2}]]\n", "zip[0][1]: keys ['alpha', 'decomposition'] differ"),
        ("name: t\nzip: [[{task: 2antt, dataset: expert}]]\n", "zip[0][0].task: task: unknown task '2antt' (did you mean '2ant'?)"),
        ("name: t\nzip: [[{task: 2ant, dataset: expret}]]\n", "zip[0][0].dataset: 'expret' is not a dataset of task '2ant'"),
        (
            "name: t\nfixed: {task: 3hopper, dataset: omiga/mamujoco/2ant/Expert}\n",
            "fixed.dataset: 'omiga/mamujoco/2ant/Expert' is not a dataset",
        ),
        ("name: t\ngrid: {alpha: [1]}\ngrid: {alpha: [2]}\n", "key 'grid' is given twice"),
        ("name: t\nfixed: {alpha: 1, alpha: 2}\n", "key 'alpha' is given twice"),
        (
            "name: t\ngrid: {alpha: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10], lr: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]}\nseeds: 10001\n",
            "up to 1,000,100 runs",
        ),
    ],
)
def test_a_malformed_spec_names_the_key(tmp_path, text, message):
    path = _write(tmp_path, text)
    with pytest.raises(SpecError) as info:
        expand(load_spec(path))
    assert str(path) in str(info.value) or "spec 't'" in str(info.value)
    assert message in str(info.value)


def test_sweep_plan_command_json_and_exit_status(tmp_path):
    proc = subprocess.run(
        [*_recipe(), "sweep", "plan", str(SWEEPS / "didactic.yaml"), "--json"], capture_output=True, text=True, timeout=120, check=True
    )
    plan = json.loads(proc.stdout.strip().splitlines()[-1])
    assert plan["total"] == 20 and plan["counts"]["decomposition"] == {"vdn": 10, "mix": 10}
    bad = subprocess.run(
        [*_recipe(), "sweep", "plan", str(_write(tmp_path, "name: t\ngrid: {alpah: [1]}\n"))], capture_output=True, text=True, timeout=120
    )
    assert bad.returncode == 2 and "grid.alpah" in bad.stderr and "did you mean 'alpha'" in bad.stderr


@pytest.mark.parametrize(
    "store, spec",
    [
        ("quick", "sweeps/quick.yaml"),
        ("didactic", "sweeps/didactic.yaml"),
        *[(s, f"sweeps/small/{s}.yaml") for s in ("svn_ablation", "svn_long", "design_space", "mix_longer")],
        *[(s, f"sweeps/small/{s}.yaml") for s in ("offline_to_online", "discrete")],
    ],
)
def test_committed_stores_hold_every_run_of_their_spec(store, spec):
    """The committed results are still the runs their specs name (a change to run_id would orphan them)."""
    from analysis import load

    root = Path(__file__).resolve().parents[1]
    stored = set(load(root / "results" / store).runs["run_id"])
    assert {cfg.run_id() for cfg in expand(load_spec(root / spec))} <= stored


def test_a_reader_that_stops_reading_gets_no_traceback():
    """`recipe sweep plan SPEC | head -1`: the pipe closes early; the command ends quietly (141, as a shell's SIGPIPE)."""
    import os
    import sys

    script = "import sys; from recipe.cli import main; sys.exit(main(['sweep', 'plan', 'sweeps/figure_main.yaml']))"
    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}  # each line written as printed, as to a terminal
    proc = subprocess.Popen([sys.executable, "-c", script], cwd=root, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    proc.stdout.close()  # the reader is gone before the first line (the child is still importing)
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) in (0, 141) and "Traceback" not in err, err
