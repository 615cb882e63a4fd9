"""marl-eval interchange against marl-eval itself (the id-marl-eval package): our export passes its
format check, goes through its data pipeline into rliable matrices of the right shape and keeps
every setting recoverable; `recipe report --baseline` draws a marl-eval file beside our runs."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from analysis import marl_eval
from analysis.report import render_report
from analysis.results import load
from analysis.synthetic import write_synthetic_store
from recipe.cli import main
from tests.test_report import _configs

SPEC = """
name: interchange
fixed: {task: 2ant, dataset: omiga/mamujoco/2ant/Expert, num_updates: 1000, eval_every: 250, log_every: 250}
grid: {decomposition: [mix, vdn], value_learning: [td, iql], alpha: [0.1, 1.0]}
seeds: 3
"""


@pytest.fixture
def store(tmp_path):
    _, configs = _configs(tmp_path, SPEC)
    score = {"mix": 0.7, "vdn": 0.5}
    return write_synthetic_store(tmp_path / "store", configs, lambda c: score[c.decomposition] + 0.1 * c.alpha + 0.01 * c.seed)


def test_export_passes_marl_evals_checks_and_pipeline(store, tmp_path):
    pytest.importorskip("marl_eval")
    from marl_eval.utils.data_processing_utils import create_matrices_for_rliable, data_process_pipeline
    from marl_eval.utils.diagnose_data_errors import DiagnoseData

    out = tmp_path / "ours.json"
    assert main(["export", "marl-eval", str(store), "--out", str(out)]) == 0
    raw = json.loads(out.read_text())
    assert list(raw) == ["mamujoco"] and list(raw["mamujoco"]) == ["2ant/omiga/mamujoco/2ant/expert"]
    algorithms = raw["mamujoco"]["2ant/omiga/mamujoco/2ant/expert"]
    assert len(algorithms) == 8 and all(len(runs) == 3 for runs in algorithms.values())
    assert "mix+iql+brac+svn alpha=0.1 tau=0.7" in algorithms and "vdn+td+brac+actor alpha=1" in algorithms
    checks = DiagnoseData(json.loads(out.read_text())).check_data()
    assert all(checks["mamujoco"].values()), checks
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        processed = data_process_pipeline(json.loads(out.read_text()), ["episode_return"])
        assert "extra" in processed  # marl-eval returns the raw data unprocessed when it finds a format problem
        final, over_time = create_matrices_for_rliable(processed, "mamujoco", ["episode_return"])
    assert final["mean_norm_episode_return"]["mix+td+brac+svn alpha=1"].shape == (3, 1)  # runs x tasks
    runs = load(store).runs
    best = runs[(runs["decomposition"] == "mix") & (runs["value_learning"] == "td") & (runs["alpha"] == 1.0)]
    exported = [algorithms["mix+td+brac+svn alpha=1"][f"seed_{s}"]["absolute_metrics"]["episode_return"][0] for s in sorted(best["seed"])]
    assert exported == pytest.approx(best.sort_values("seed")["best_eval_return_mean"].tolist())
    side = json.loads((tmp_path / "ours.algorithms.json").read_text())
    assert side["mix+iql+brac+svn alpha=0.1 tau=0.7"]["expectile"] == 0.7 and side["vdn+td+brac+actor alpha=1"]["num_updates"] == 1000
    steps = algorithms["vdn+td+brac+actor alpha=1"]["seed_0"]
    run_id = runs[(runs["decomposition"] == "vdn") & (runs["value_learning"] == "td") & (runs["alpha"] == 1.0) & (runs["seed"] == 0)][
        "run_id"
    ]
    curve = load(store).curves.set_index("run_id").loc[run_id.item()].dropna(subset=["eval_return_mean"])
    assert [steps[f"step_{k}"]["step_count"] for k in range(len(curve))] == curve["step"].tolist()  # one step per evaluation
    assert [steps[f"step_{k}"]["episode_return"][0] for k in range(len(curve))] == pytest.approx(curve["eval_return_mean"].tolist())


def test_cells_whose_other_settings_differ_get_distinct_names(store, tmp_path):
    runs = load(store).runs.copy()
    cell = (runs["decomposition"] == "mix") & (runs["value_learning"] == "td") & (runs["alpha"] == 1.0)
    runs.loc[cell & (runs["seed"] == 0), "lr"] = 1e-3  # one run of the cell at another learning rate
    names, table = marl_eval.algorithm_names(runs)
    clashing = names[names.str.contains(" h=")]
    assert clashing.nunique() == 2 and {table[n]["lr"] for n in clashing} == {1e-3, 3e-4}


def test_report_draws_a_marl_eval_baseline_beside_our_runs(store, tmp_path):
    baseline = {
        "mamujoco": {
            "2ant/omiga/mamujoco/2ant/expert": {
                "omiga": {
                    f"{k}": {"step_0": {"step_count": 1000, "episode_return": [1.0]}, "absolute_metrics": {"episode_return": [v]}}
                    for k, v in enumerate((2000.0, 2100.0))
                },  # fmt: skip
                "iql": {"0": {"step_0": {"step_count": 1000, "episode_return": [900.0, 1100.0]}}},  # no absolute_metrics: the last step
            },
            "4ant": {"omiga": {"0": {"absolute_metrics": {"episode_return": [5.0]}}}},
        }
    }
    path = tmp_path / "published.json"
    path.write_text(json.dumps(baseline))
    table = marl_eval.beside_ours(load(store).runs, marl_eval.load_baseline(path))
    published = table[table["source"] == "baseline"].set_index("method")["episode_return"]
    assert published.to_dict() == {"iql": 1000.0, "omiga": 2050.0}  # 4ant matches nothing here
    assert set(table.loc[table["source"] == "marl-recipe", "method"]) == {
        "mix+td+brac+svn",
        "mix+iql+brac+svn",
        "vdn+td+brac+actor",
        "vdn+iql+brac+actor",
    }
    summary = render_report(store, tmp_path / "report", baseline=path)
    assert "baseline" in summary["rendered"]
    page = (tmp_path / "report" / "index.html").read_text()
    assert "Beside published results: published.json" in page and "no normalisation" in page
    other = tmp_path / "other.json"
    other.write_text(json.dumps({"smac_v1": {"3m": {"qmix": {"0": {"absolute_metrics": {"episode_return": [np.pi]}}}}}}))
    assert "baseline" in render_report(store, tmp_path / "report2", baseline=other)["skipped"]
    assert "none of its tasks (3m) matches" in (tmp_path / "report2" / "index.html").read_text()
    (tmp_path / "broken.json").write_text("{not json")
    assert main(["report", str(store), "--baseline", str(tmp_path / "broken.json")]) == 2


def _producer_files(tmp_path):
    """One task our store has, as three producers write it (their documented schemas): OG-MARL's
    evaluator and Mava name the return `mean_episode_return`, BenchMARL `return`; runs of uneven
    length (12 and 3 steps: the last step is step_11, after step_9 in numeric order only)."""
    task = "2ant/omiga/mamujoco/2ant/expert"

    def run(metric, values, absolute=True):
        steps = {f"step_{k}": {"step_count": 1000 * (k + 1), metric: [v]} for k, v in enumerate(values)}
        return {**steps, **({"absolute_metrics": {metric: [max(values)]}} if absolute else {})}

    files = {
        "og-marl": {"mamujoco": {task: {"iql+cql": {"seed_0": run("mean_episode_return", [10.0 * k for k in range(12)], absolute=False)}}}},
        "mava": {
            "mamujoco": {task: {"ff_mappo": {"0": run("mean_episode_return", [5.0, 7.0, 9.0]), "1": run("mean_episode_return", [1.0])}}}
        },
        "benchmarl": {"mamujoco": {task: {"masac": {"seed_0": run("return", [3.0, 4.0, 2.0])}}}},
    }
    paths = {}
    for name, data in files.items():
        paths[name] = tmp_path / f"{name}.json"
        paths[name].write_text(json.dumps(data))
    return paths


def test_a_baseline_from_any_producer_is_read_by_its_own_metric_and_steps(store, tmp_path):
    paths = _producer_files(tmp_path)
    og = marl_eval.load_baseline(paths["og-marl"])
    assert og["metric"].tolist() == ["mean_episode_return"] and og["episode_return"].tolist() == [110.0]  # step_11, not step_9
    mava = marl_eval.load_baseline(paths["mava"]).set_index("run")
    assert mava.loc["0", "episode_return"] == 9.0 and mava.loc["1", "episode_return"] == 1.0 and mava["steps"].tolist() == [3, 1]
    assert marl_eval.load_baseline(paths["benchmarl"])["episode_return"].tolist() == [4.0]
    assert marl_eval.load_baseline(paths["mava"], metric="MEAN_EPISODE_RETURN")["episode_return"].tolist() == [9.0, 1.0]
    for name in paths:
        summary = render_report(store, tmp_path / f"report-{name}", baseline=paths[name])
        assert "baseline" in summary["rendered"], summary["why_skipped"]


def test_a_baseline_without_the_metric_skips_its_section_with_the_reason_and_the_report_goes_on(store, tmp_path, capsys):
    path = _producer_files(tmp_path)["benchmarl"]
    summary = render_report(store, tmp_path / "report", baseline=path, baseline_metric="win_rate")
    assert "baseline" in summary["skipped"] and summary["rendered"]  # the other figures are drawn
    reason = summary["why_skipped"]["baseline"]
    assert "no run has win_rate (its metrics: return)" in reason and "--baseline-metric" in reason
    assert "no run has win_rate" in (tmp_path / "report" / "index.html").read_text()
    code = main(["report", str(store), "--out", str(tmp_path / "cli"), "--baseline", str(path), "--baseline-metric", "win_rate"])
    assert code == 0 and "baseline skipped: --baseline" in capsys.readouterr().err
