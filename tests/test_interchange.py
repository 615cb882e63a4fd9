"""marl-eval interchange against marl-eval itself (the id-marl-eval package): our export passes its
format check, goes through its data pipeline into rliable matrices of the right shape and keeps
every setting recoverable; `recipe report --baseline` draws a marl-eval file beside our runs."""

from __future__ import annotations

import hashlib
import json
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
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


@pytest.mark.slow  # ~25-30 s on an AVX2 core: in .ci/run's `pytest -m slow`, out of the default suite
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


# --- recipe import marl-eval: a published file as a results store (files in tests/data/marl_eval/, their README says whose format)
DATA = Path(__file__).parent / "data" / "marl_eval"


def _import(name, tmp_path, *extra):
    out = tmp_path / name.removesuffix(".json")
    assert main(["import", "marl-eval", str(DATA / name), "--as", str(out), *extra]) == 0
    return load(out)


def _file_steps(run: dict, metric: str) -> list[tuple[int, list[float]]]:
    """(step_count, the metric's list) of a run's steps, in step_count order (independent of the importer)."""
    steps = [v for k, v in run.items() if k.startswith("step_")]
    return [(s["step_count"], s[metric]) for s in sorted(steps, key=lambda s: s["step_count"])]


def _check_against_file(res, name: str, metric: str):
    """Every run of the file is one runs row; every step one curves row with the file's numbers."""
    data = json.loads((DATA / name).read_text())
    runs = res.runs.set_index(["algorithm", "run"])
    expected = [
        (env, task, algo, run) for env, tasks in data.items() for task, algos in tasks.items() for algo, r in algos.items() for run in r
    ]
    assert len(res.runs) == len(expected) and res.runs["run_id"].is_unique
    for env, task, algo, run in expected:
        row, file_run = runs.loc[(algo, run)], data[env][task][algo][run]
        assert (row["environment"], row["task"], row["metric"], row["status"]) == (env, task, metric, "ok")
        assert row["seed"] == int(run.rsplit("_", 1)[-1]) and row["label"] == f"{algo} ({name})"
        steps = _file_steps(file_run, metric)
        curve = res.curves[res.curves["run_id"] == row["run_id"]].sort_values("step")
        assert curve["step"].tolist() == [s for s, _ in steps] and curve["eval_step"].tolist() == list(range(len(steps)))
        assert curve["eval_return_mean"].tolist() == pytest.approx([np.mean(v) for _, v in steps])
        assert curve["eval_return_min"].tolist() == pytest.approx([min(v) for _, v in steps])
        assert curve["eval_return_episodes"].tolist() == [len(v) for _, v in steps]
        assert row["eval_return_mean"] == pytest.approx(np.mean(steps[-1][1])) and row["steps"] == steps[-1][0]
        absolute = file_run["absolute_metrics"].get(metric)
        best = np.mean(absolute) if absolute else max(np.mean(v) for _, v in steps)
        assert row["best_eval_return_mean"] == pytest.approx(best) and row["evaluations"] == len(steps)
        assert np.isnan(row["absolute_return"]) if not absolute else row["absolute_return"] == pytest.approx(np.mean(absolute))
    digest = hashlib.sha256((DATA / name).read_bytes()).hexdigest()
    assert set(res.runs["source_sha256"]) == {digest} and set(res.runs["source_format"]) == {"marl-eval"}
    assert set(res.runs["imported_from"]) == {str(DATA / name)}
    assert not {"decomposition", "value_learning", "alpha", "lr"} & set(res.runs.columns)  # no config of ours made up for them
    return runs


def test_import_og_marl_file(tmp_path):
    res = _import("og-marl.json", tmp_path)
    runs = _check_against_file(res, "og-marl.json", "episode_return")
    first = runs.loc[("iddpg+cql", "seed_0")]
    assert first["task"] == "6halfcheetah_Medium" and first["dataset"] == "" and first["environment"] == "mamujoco"
    assert first["eval_return_mean"] == 2104.0 and first["best_eval_return_mean"] == 2068.5  # step_10 is last; absolute: the score
    assert first["steps"] == 10000 and first["evaluations"] == 11
    stopped = runs.loc[("iddpg+cql", "seed_1")]  # stopped early: an empty absolute_metrics, its best step is its score
    assert stopped["best_eval_return_mean"] == 455.5 and np.isnan(stopped["absolute_return"]) and stopped["steps"] == 1000
    assert runs.loc[("maddpg+cql", "seed_0"), "best_eval_return_mean"] == 1187.25
    assert len(pd.read_parquet(tmp_path / "og-marl" / "runs")) == 3  # plain pandas reads it too


def test_import_mava_file(tmp_path):
    res = _import("mava.json", tmp_path)
    runs = _check_against_file(res, "mava.json", "mean_episode_return")
    assert set(res.runs["environment"]) == {"Smax"} and set(res.runs["task"]) == {"2s3z"}
    ippo = runs.loc[("ff_ippo", "seed_0")]
    assert ippo["best_eval_return_mean"] == 16.5 and ippo["eval_return_mean"] == 15.75
    assert ippo["absolute_win_rate"] == 56.25 and ippo["absolute_steps_per_second"] == 4980.0
    assert runs.loc[("ff_ippo", "seed_1"), "evaluations"] == 5 and runs.loc[("ff_ippo", "seed_1"), "steps"] == 100000
    mappo = runs.loc[("rec_mappo", "seed_0")]  # absolute metric off: its best evaluation
    assert mappo["best_eval_return_mean"] == 10.25 and np.isnan(mappo["absolute_win_rate"])
    curve = res.curves[res.curves["run_id"] == ippo["run_id"]].sort_values("step")
    assert curve["win_rate"].tolist() == [0.0, 12.5, 50.0] and curve["elapsed_time"].tolist() == [0.0, 8.25, 16.5]
    assert curve["steps_per_second"].tolist() == [5012.5, 5110.0, 5098.5]
    table = res.runs.groupby("algorithm")["best_eval_return_mean"].mean()  # the README's query
    assert table.to_dict() == pytest.approx({"ff_ippo": 17.125, "rec_mappo": 10.25})


def test_import_benchmarl_file(tmp_path):
    res = _import("benchmarl.json", tmp_path)
    runs = _check_against_file(res, "benchmarl.json", "return")
    mappo = runs.loc[("mappo", "seed_0")]
    assert mappo["eval_return_mean"] == pytest.approx(np.mean([-20.5, -19.0, -21.75])) and mappo["best_eval_return_mean"] == -19.0
    assert mappo["absolute_agents_return"] == -19.0 and mappo["steps"] == 240000
    curve = res.curves[res.curves["run_id"] == mappo["run_id"]].sort_values("step")
    assert curve["step"].tolist() == [6000, 120000, 240000]  # step_0 after the first batch, then every evaluation_interval
    assert curve["eval_return_max"].tolist() == [-29.25, -22.5, -19.0]
    assert curve["eval_return_std"].tolist() == pytest.approx(
        [np.std([-31.5, -29.25, -33.0]), np.std([-24.75, -22.5, -26.25]), np.std([-20.5, -19.0, -21.75])]
    )
    assert curve["agents_return"].tolist() == pytest.approx(curve["eval_return_mean"].tolist())  # one group: its return is the team's
    other = _import("benchmarl.json", tmp_path / "by-name", "--metric", "AGENTS_RETURN")
    assert set(other.runs["metric"]) == {"agents_return"}


def test_import_of_our_own_export_gives_back_our_numbers(store, tmp_path):
    ours = load(store)
    assert main(["export", "marl-eval", str(store), "--out", str(tmp_path / "ours.json")]) == 0
    out = tmp_path / "back"
    assert main(["import", "marl-eval", str(tmp_path / "ours.json"), "--as", str(out)]) == 0
    back = load(out)
    assert set(back.runs["task"]) == {"2ant"} and set(back.runs["dataset"]) == {"omiga/mamujoco/2ant/expert"}
    runs = ours.runs.assign(algorithm=marl_eval.algorithm_names(ours.runs)[0])
    merged = runs.merge(back.runs, on=["algorithm", "seed"], suffixes=("", "_back"))
    assert len(merged) == len(runs) == len(back.runs)  # every run comes back once, under its cell's name and its seed
    for column in ("best_eval_return_mean", "best_eval_normalized_mean", "eval_return_mean", "eval_normalized_mean"):
        assert merged[f"{column}_back"].tolist() == pytest.approx(merged[column].tolist()), column
    assert len(back.curves) == int(ours.curves["eval_return_mean"].notna().sum())


def test_import_refuses_a_store_of_ours_replaces_an_import_and_writes_whole(store, tmp_path, capsys, monkeypatch):
    before = sorted(p.relative_to(store) for p in store.rglob("*"))
    assert main(["import", "marl-eval", str(DATA / "mava.json"), "--as", str(store)]) == 2
    err = capsys.readouterr().err
    assert f"{store} holds 24 runs of our own" in err and "Traceback" not in err
    assert sorted(p.relative_to(store) for p in store.rglob("*")) == before
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    assert main(["import", "marl-eval", str(DATA / "mava.json"), "--as", str(tmp_path / "other")]) == 2
    assert "is not an imported store" in capsys.readouterr().err

    target = tmp_path / "imported"
    assert main(["import", "marl-eval", str(DATA / "mava.json"), "--as", str(target)]) == 0
    capsys.readouterr()
    assert main(["import", "marl-eval", str(DATA / "og-marl.json"), "--as", str(target)]) == 0  # an earlier import: replaced whole
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["replaced"] is True
    assert set(load(target).runs["algorithm"]) == {"iddpg+cql", "maddpg+cql"} and len(load(target).curves) == 16

    def broken(table, path):
        raise OSError("disk full")

    monkeypatch.setattr("recipe.io.write_parquet_atomic", broken)  # a write that fails: the earlier import stays, no leftovers
    assert main(["import", "marl-eval", str(DATA / "benchmarl.json"), "--as", str(target)]) == 2
    assert "disk full" in capsys.readouterr().err
    assert set(load(target).runs["algorithm"]) == {"iddpg+cql", "maddpg+cql"}
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []
    assert main(["import", "marl-eval", str(DATA / "benchmarl.json"), "--as", str(tmp_path / "new")]) == 2
    assert not (tmp_path / "new").exists()


def test_report_and_export_of_an_imported_store_say_why_not(tmp_path, capsys):
    _import("og-marl.json", tmp_path)
    capsys.readouterr()
    assert main(["report", str(tmp_path / "og-marl"), "--out", str(tmp_path / "report")]) == 2
    err = capsys.readouterr().err
    assert "is imported from the marl-eval file" in err and "--baseline" in err and "Traceback" not in err
    assert main(["export", "marl-eval", str(tmp_path / "og-marl"), "--out", str(tmp_path / "x.json")]) == 2
    assert "imported from the marl-eval file" in capsys.readouterr().err
    assert main(["import", "marl-eval", str(DATA / "og-marl.json"), "--as", str(tmp_path / "w"), "--metric", "win_rate"]) == 2
    assert "no run has win_rate (its metrics: episode_return); name one with --metric" in capsys.readouterr().err


def test_a_sweep_refuses_to_run_into_an_imported_store(tmp_path, capsys):
    _import("og-marl.json", tmp_path)
    before = sorted(p.name for p in (tmp_path / "og-marl" / "runs").iterdir())
    capsys.readouterr()
    spec = Path(__file__).parent.parent / "sweeps" / "quick.yaml"
    assert main(["sweep", "run", str(spec), "--results", str(tmp_path / "og-marl"), "--executor", "serial"]) == 2
    err = capsys.readouterr().err
    assert "is imported from the marl-eval file" in err and "--results" in err and "Traceback" not in err
    assert sorted(p.name for p in (tmp_path / "og-marl" / "runs").iterdir()) == before  # nothing ran, nothing written


def test_og_marl_task_names_match_our_task_and_dataset():
    baseline = marl_eval.load_baseline(DATA / "og-marl.json")  # task `<scenario>_<dataset>`: 6halfcheetah_medium
    ours = pd.DataFrame(
        {
            "task": ["6halfcheetah", "6halfcheetah"],
            "dataset": ["medium", "expert"],
            "status": ["ok", "ok"],
            "best_eval_return_mean": [1500.0, 3000.0],
            **{c: [v, v] for c, v in zip(marl_eval.CELL, ("mix", "td", "brac", "svn"), strict=True)},
        }
    )
    table = marl_eval.beside_ours(ours, baseline)
    assert table.loc[table["source"] == "marl-recipe", "episode_return"].tolist() == [1500.0]  # the medium run only
    assert table.loc[table["source"] == "baseline"].set_index("method")["episode_return"].to_dict() == {
        "iddpg+cql": pytest.approx((2068.5 + 455.5) / 2),
        "maddpg+cql": 1187.25,
    }


@pytest.mark.parametrize(
    "step, said",
    [
        ({"step_count": 100, "episode_return": [float("nan")]}, "episode_return holds nan, not a finite number"),
        ({"step_count": 100, "episode_return": ["high"]}, "episode_return holds 'high', not a finite number"),
        ({"episode_return": [1.0]}, "step_0: step_count is 'missing', not a finite number"),
    ],
    ids=["nan-return", "string-return", "no-step-count"],
)
def test_a_marl_eval_file_with_returns_that_are_not_numbers_is_refused_in_one_line(tmp_path, capsys, step, said):
    # Fault 12 of issue 41 (and 11's baseline with string returns): such files were imported silently
    # (their values dropped, or every step counted 0) or a TypeError traceback.
    from recipe.cli import main

    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"mamujoco": {"2ant": {"mix": {"seed_0": {"step_0": step}}}}}))
    assert main(["import", "marl-eval", str(bad), "--as", str(tmp_path / "store")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and said in err[0] and "mamujoco/2ant/mix/seed_0" in err[0], err
    assert not (tmp_path / "store").exists()
    if "step_count" in step:  # the same values where a report reads published results
        baseline = tmp_path / "published.json"
        published = {"0": {"absolute_metrics": {"episode_return": step["episode_return"]}}}
        baseline.write_text(json.dumps({"mamujoco": {"2ant": {"mix": published}}}))
        with pytest.raises(ValueError, match="not a finite number"):
            from analysis.marl_eval import load_baseline

            load_baseline(baseline)
