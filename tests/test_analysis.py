"""The analysis against synthetic results stores whose right answers are known by construction:
which bar is best and which runner-up, which marginal wins, what the held-out selection reports,
and that the loader reads compacted, hidden, duplicated and partial stores correctly."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from analysis import curve_figures, figures, load, scores
from analysis.synthetic import FINAL_DROP, write_synthetic_store
from recipe.options import NORMALIZATIONS
from sweeps.expand import expand
from sweeps.spec import load_spec

# Two tasks of the paper's figure_main, two datasets each, two alphas, two expectiles, four seeds.
SPEC = """
name: known
fixed: {mode: offline, num_updates: 1000, eval_every: 500, log_every: 100}
grid:
  decomposition: [cen, mix, vdn, dec]
  value_learning: [td, sarsa, iql]
  extraction: [brac, awr]
  alpha: [1.0, 3.0]
conditional:
  - when: {value_learning: iql}
    grid: {expectile: [0.7, 0.9]}
zip:
  - - {task: 2ant, dataset: omiga/mamujoco/2ant/Expert}
    - {task: 2ant, dataset: omiga/mamujoco/2ant/Medium}
    - {task: 3hopper, dataset: omiga/mamujoco/3hopper/Expert}
    - {task: 3hopper, dataset: omiga/mamujoco/3hopper/Medium}
seeds: 4
"""

# score = D[task][decomposition] + V[value learning] + E[extraction] + dataset offset + alpha effect.
# Alpha 1.0 adds 0.1 on every seed; alpha 3.0 adds +0.3 on seeds 0-1 and -0.3 on seeds 2-3 (mean 0):
# every seed choosing (the paper) picks 1.0; seeds 0-1 choosing (held out) pick 3.0 and report -0.3.
D = {"2ant": {"cen": 0.30, "mix": 0.40, "vdn": 0.10, "dec": 0.00}, "3hopper": {"cen": 0.45, "mix": 0.35, "vdn": 0.10, "dec": 0.05}}
V = {"td": 0.00, "sarsa": 0.02, "iql": 0.04}
E = {"brac": 0.00, "awr": 0.10}
DATASET = {"Expert": 0.2, "Medium": 0.0}


def known_score(cfg) -> float:
    alpha = 0.1 if cfg.alpha == 1.0 else (0.3 if cfg.seed < 2 else -0.3)
    return D[cfg.task][cfg.decomposition] + V[cfg.value_learning] + E[cfg.extraction] + DATASET[cfg.dataset.rsplit("/", 1)[-1]] + alpha


@pytest.fixture(scope="module")
def configs(tmp_path_factory):
    path = tmp_path_factory.mktemp("spec") / "known.yaml"
    path.write_text(SPEC)
    return expand(load_spec(path))


@pytest.fixture(scope="module")
def store(configs, tmp_path_factory):
    return write_synthetic_store(tmp_path_factory.mktemp("store"), configs, known_score)


def test_load_has_every_run_typed_with_config_columns(store, configs):
    results = load(store)
    assert len(results.runs) == len(configs) == 4 * 2 * 2 * 4 * 4 * 4  # 4 value-learning cells: td, sarsa, iql x 2
    assert set(results.runs["run_id"]) == {c.run_id() for c in configs}
    assert results.runs["alpha"].dtype == np.float64 and results.runs["seed"].dtype == np.int64
    assert {"decomposition", "value_learning", "extraction", "expectile", "code_version"} <= set(results.runs.columns)
    assert len(results.curves) == 11 * len(configs) and results.curves["step"].dtype == np.int64


def test_best_and_runner_up_bars(store):
    bars = scores.main_bars(load(store).runs).set_index(["task", *scores.COMBINATION])
    # 2ant: mix + iql + awr = 0.40 + 0.04 + 0.10 + 0.1 (alpha) + 0.1 (mean dataset offset); runner-up mix + sarsa + awr.
    assert bars.loc[("2ant", "mix", "iql", "awr"), "rank"] == 1
    assert bars.loc[("2ant", "mix", "sarsa", "awr"), "rank"] == 2
    assert bars.loc[("2ant", "mix", "iql", "awr"), "score"] == pytest.approx(0.40 + 0.04 + 0.10 + 0.1 + 0.1)
    assert bars.loc[("3hopper", "cen", "iql", "awr"), "rank"] == 1  # on 3hopper the centralized critic wins
    assert bars.loc[("3hopper", "cen", "sarsa", "awr"), "rank"] == 2
    assert len(bars) == 2 * 24 and bars["complete"].all()


def test_marginals(store):
    bars = scores.main_bars(load(store).runs)
    top = scores.marginal(bars, "extraction").set_index(["task", "decomposition", "value_learning"])
    right = scores.marginal(bars, "value_learning").set_index(["task", "decomposition", "extraction"])
    assert top["rank"].idxmin() == ("2ant", "mix", "iql")  # rank 1 of 2ant sorts first
    assert top.loc["3hopper"]["rank"].idxmin() == ("cen", "iql")
    assert top.loc[("2ant", "mix", "iql"), "score"] == pytest.approx(0.40 + 0.04 + 0.05 + 0.1 + 0.1)  # mean of brac, awr
    assert right.loc["2ant"]["rank"].idxmin() == ("mix", "awr") and right.loc["3hopper"]["rank"].idxmin() == ("cen", "awr")
    assert right.loc[("3hopper", "cen", "brac"), "score"] == pytest.approx(0.45 + 0.02 + 0.1 + 0.1)  # mean over td, sarsa, iql


def test_paper_selection_and_held_out_seeds(store):
    runs = load(store).runs
    paper = scores.select(runs)
    assert set(paper["alpha"]) == {1.0} and set(paper["seed"]) == {0, 1, 2, 3}
    held_out = scores.select(runs, scores.Selection(choose_seeds=(0, 1)))
    assert set(held_out["alpha"]) == {3.0} and set(held_out["seed"]) == {2, 3}  # chosen on 0-1, reported by 2-3
    gap = scores.main_bars(runs)["score"] - scores.main_bars(runs, scores.Selection(choose_seeds=(0, 1)))["score"]
    assert np.allclose(gap, 0.1 - -0.3)  # the optimism the held-out seeds remove
    final = scores.main_bars(runs, scores.Selection(metric="final"))
    assert np.allclose(scores.main_bars(runs)["score"] - final["score"], FINAL_DROP)


def test_a_selection_asking_for_seeds_the_runs_lack_says_so(store):
    """Issue 29: choosing on every seed the store has left nothing to report, and every bar read 0."""
    runs = load(store).runs  # seeds 0-3
    with pytest.warns(UserWarning, match=r"no seed \[7\] \(theirs: \[0, 1, 2, 3\]\)"):
        assert set(scores.select(runs, scores.Selection(choose_seeds=(0, 7)))["seed"]) == {1, 2, 3}
    with pytest.raises(ValueError, match=r"every seed of the runs \(\[0, 1, 2, 3\]\) chooses"):
        scores.main_bars(runs, scores.Selection(choose_seeds=(0, 1, 2, 3)))


def test_selection_names_the_settings_that_split_a_cell_not_the_results(store):
    runs = load(store).runs
    twin = runs.assign(critic_optimizer="sgd", run_id=runs["run_id"] + "-sgd")  # results differ per run anyway
    with pytest.raises(ValueError, match=r"\(e\.g\. \['critic_optimizer'\]\); filter them first"):
        scores.select(pd.concat([runs, twin], ignore_index=True))


def _hand_written_iqm(values: np.ndarray) -> float:
    """The IQM this project computed by hand before rliable (issue 18): mean of the middle 50%."""
    x = np.sort(values.ravel())
    cut = int(0.25 * len(x))
    return float(x[cut : len(x) - cut].mean())


def _hand_written_bootstrap(matrix: np.ndarray, reps: int, seed: int) -> tuple[float, float]:
    """Its stratified bootstrap: resample runs with replacement within each stratum (column)."""
    rng = np.random.default_rng(seed)
    runs, strata = matrix.shape
    boot = [_hand_written_iqm(matrix[rng.integers(0, runs, (runs, strata)), np.arange(strata)]) for _ in range(reps)]
    return tuple(np.percentile(boot, [2.5, 97.5]))


def test_rliable_agrees_with_the_hand_written_statistics_it_replaced():
    rng = np.random.default_rng(0)
    chosen = pd.DataFrame(
        {
            "task": np.repeat(["t1", "t2", "t3"], 16),
            "dataset": "d",
            "decomposition": "mix",
            "seed": np.tile(np.arange(16), 3),
            "score": np.concatenate([rng.normal(m, 0.1, 16) for m in (0.2, 0.5, 0.8)]),
        }
    )
    table = scores.aggregates(chosen, ["decomposition"], reps=2000)
    matrix = scores.score_matrix(chosen, ["task", "dataset"])  # [16 seeds, 3 strata]
    assert matrix.shape == (16, 3) and np.allclose(matrix[:, 1], chosen["score"][16:32])
    row = table.iloc[0]
    assert row["iqm"] == pytest.approx(_hand_written_iqm(matrix), abs=1e-12)  # the same estimator, exactly
    assert row["mean"] == pytest.approx(matrix.mean()) and row["median"] == pytest.approx(np.median(matrix.mean(0)))
    assert row["optimality_gap"] == pytest.approx(1 - np.minimum(matrix, 1).mean())
    low, high = _hand_written_bootstrap(matrix, 2000, seed=1)
    assert row["iqm_low"] == pytest.approx(low, abs=0.01) and row["iqm_high"] == pytest.approx(high, abs=0.01)  # two RNGs
    assert row["runs"] == 48
    again = scores.aggregates(chosen, ["decomposition"], reps=2000)
    assert again.equals(table)  # seeded: the report does not change from one rendering to the next


def test_probability_of_improvement_and_profiles_from_rliable():
    rng = np.random.default_rng(1)
    rows = []
    for decomposition, shift in (("mix", 0.3), ("cen", 0.0)):
        for task in ("a", "b"):
            for seed in range(8):
                rows.append({"task": task, "dataset": "d", "decomposition": decomposition, "value_learning": "td",
                             "extraction": "brac", "seed": seed, "score": rng.normal(0.4 + shift, 0.05)})  # fmt: skip
    chosen = pd.DataFrame(rows)
    table = scores.probability_of_improvement(chosen, reps=200)
    assert list(table["x"] + ">" + table["y"]) == ["mix>cen"]  # the only comparison these runs hold
    row = table.iloc[0]
    assert row["probability"] == pytest.approx(1.0) and row["strata"] == 2 and row["low"] <= 1.0 <= row["high"] + 1e-12
    within = scores.probability_of_improvement(chosen, reps=50, within="value_learning")
    assert list(within["value_learning"]) == ["td"] and within.iloc[0]["probability"] == pytest.approx(1.0)
    flipped = chosen.assign(score=np.where(chosen["decomposition"] == "mix", chosen["score"] - 0.6, chosen["score"]))
    assert scores.probability_of_improvement(flipped, reps=50).iloc[0]["probability"] == pytest.approx(0.0)
    taus, profiles, cis = scores.performance_profiles(chosen, "decomposition", taus=np.array([0.0, 0.55, 2.0]), reps=50)
    assert profiles["mix"].tolist() == [1.0, 1.0, 0.0] and profiles["cen"].tolist() == [1.0, 0.0, 0.0]
    assert cis["mix"].shape == (2, 3)


def test_loader_reads_parts_skips_hidden_and_drops_duplicates(tmp_path, configs):
    some = configs[:6]
    write_synthetic_store(tmp_path, some, lambda c: 0.5)
    runs = pq.read_table(tmp_path / "runs" / "part-synthetic.parquet")
    # One run's own file beside the part that also holds it (mid-compaction), with another value:
    # the first file in name order wins, and its curves are not doubled.
    pq.write_table(
        runs.slice(0, 1).set_column(runs.schema.get_field_index("seconds"), "seconds", pa.array([99.0])),
        tmp_path / "runs" / f"{some[0].run_id()}.parquet",
    )
    pq.write_table(runs.slice(1, 1), tmp_path / "runs" / ".in-progress.parquet.tmp.parquet")
    pq.write_table(runs.slice(1, 1), tmp_path / "runs" / "_hidden.parquet")
    # A two-step-game run file with q_tot_* columns the others lack.
    extra = pa.table({"run_id": ["twostep"], "status": ["ok"], "q_tot_0_00": [7.0]})
    pq.write_table(extra, tmp_path / "runs" / "twostep.parquet")
    results = load(tmp_path)
    assert len(results.runs) == 7 and results.duplicates == 1 and results.files["runs"] == 3
    assert results.runs.set_index("run_id").loc[some[0].run_id(), "seconds"] == 99.0
    assert results.runs["q_tot_0_00"].isna().sum() == 6
    assert len(results.curves) == 6 * 11


def test_strings_read_encoded_load_as_the_plain_strings_would(tmp_path, configs):
    """analysis.load reads a study's strings dictionary-encoded (a million runs' task names are four
    values): the frame is the one plain strings give, None where a file lacks the value or the column."""
    from analysis.results import runs_frame
    from jobs.store import ResultsStore

    write_synthetic_store(tmp_path, configs[:6], lambda c: 0.5)
    runs = pq.read_table(tmp_path / "runs" / "part-synthetic.parquet")
    pq.write_table(runs.slice(0, 3), tmp_path / "runs" / "part-synthetic.parquet")
    host = runs.schema.get_field_index("host")
    other_hosts = runs.slice(3, 2).set_column(host, "host", pa.array([None, "elsewhere"], pa.string()))
    pq.write_table(other_hosts, tmp_path / "runs" / "part-b.parquet")
    pq.write_table(runs.slice(5, 1).remove_column(host), tmp_path / "runs" / "part-c.parquet")  # a file without the column
    loaded = load(tmp_path).runs
    plain = runs_frame(ResultsStore(tmp_path).read_table("runs")[0])  # every string a string of its own
    pd.testing.assert_frame_equal(loaded, plain, check_exact=True)
    assert loaded["host"].dtype == object and [type(v).__name__ for v in loaded["host"]] == [type(v).__name__ for v in plain["host"]]
    here = runs.column("host")[0].as_py()  # files in name order: part-b, part-c, then the synthetic part
    assert loaded["host"].tolist() == [None, "elsewhere", None, here, here, here] and loaded["task"].map(type).eq(str).all()


def test_curves_without_a_runs_row_are_not_results(tmp_path, configs):
    write_synthetic_store(tmp_path, configs[:3], lambda c: 0.5)
    runs = pq.read_table(tmp_path / "runs" / "part-synthetic.parquet")
    pq.write_table(runs.slice(0, 2), tmp_path / "runs" / "part-synthetic.parquet")  # the third run is still in flight
    results = load(tmp_path)
    assert len(results.runs) == 2 and set(results.curves["run_id"]) == set(results.runs["run_id"])


def test_empty_and_absent_stores(tmp_path):
    (tmp_path / "runs").mkdir()
    results = load(tmp_path)
    assert results.runs.empty and results.curves.empty
    with pytest.raises(FileNotFoundError):
        load(tmp_path / "nowhere")


def test_partial_study_marks_missing_and_incomplete_cells(configs, tmp_path):
    # No dec runs at all on 2ant, and mix + td + brac only on 2ant's Expert dataset.
    def dropped(c):
        return (c.task == "2ant" and c.decomposition == "dec") or (
            c.task == "2ant" and (c.decomposition, c.value_learning, c.extraction) == ("mix", "td", "brac") and "Medium" in c.dataset
        )

    write_synthetic_store(tmp_path, [c for c in configs if not dropped(c)], known_score)
    bars = scores.main_bars(load(tmp_path).runs).set_index(["task", *scores.COMBINATION])
    assert bars.loc["2ant"].loc["dec"]["score"].isna().all() and (bars.loc["2ant"].loc["dec"]["rank"] == 0).all()
    assert not bars.loc[("2ant", "mix", "td", "brac"), "complete"] and bars.loc[("2ant", "mix", "td", "brac"), "datasets"] == 1
    assert bars.loc[("2ant", "mix", "td", "brac"), "rank"] == 0  # incomplete bars are not ranked
    assert bars.loc[("2ant", "mix", "iql", "awr"), "rank"] == 1
    top = scores.marginal(bars.reset_index(), "extraction").set_index(["task", "decomposition", "value_learning"])
    assert not top.loc[("2ant", "mix", "td"), "complete"] and not top.loc[("2ant", "dec", "iql"), "complete"]
    fig = figures.main_figure(bars.reset_index(), top.reset_index(), scores.marginal(bars.reset_index(), "value_learning"))
    ax = fig.subfigs[0].axes[0]
    assert sum(p.get_gid() == "missing" for p in ax.patches) == 6 and sum(t.get_text() == "n/a" for t in ax.texts) == 6


def test_main_figure_colours_best_and_runner_up(store):
    bars = scores.main_bars(load(store).runs)
    fig = figures.main_figure(bars, scores.marginal(bars, "extraction"), scores.marginal(bars, "value_learning"))
    main = fig.subfigs[0].axes[0]  # 2ant's bars, in decomposition-major order
    colours = {p.get_gid(): p.get_facecolor()[:3] for p in main.patches}
    from matplotlib.colors import to_rgb

    assert np.allclose(colours["rank1"], to_rgb(figures.BEST)) and np.allclose(colours["rank2"], to_rgb(figures.RUNNER_UP))
    labels = [t.get_text() for t in main.get_xticklabels()]
    heights = [p.get_height() for p in main.patches]
    best = int(np.argmax(heights))
    assert labels[best] == "iql·awr" and best // 6 == scores.present(load(store).runs, "decomposition").index("mix")


def test_didactic_matrices_mean_and_two_std(tmp_path):
    from recipe.config import RunConfig

    runs = [RunConfig(task="two_step_game", decomposition=d, seed=s, num_updates=10) for d in ("vdn", "mix") for s in range(3)]

    def q(cfg):
        m = np.zeros((3, 2, 2))
        m[2, 1, 1] = (8.0 if cfg.decomposition == "mix" else 6.5) + (cfg.seed - 1)  # seeds 0..2: -1, 0, +1
        return m

    write_synthetic_store(tmp_path, runs, lambda c: 7.0, q_tot=q)
    matrices = figures.didactic_matrices(load(tmp_path).runs)
    assert list(matrices) == ["vdn", "mix"]  # the paper's rows
    mean, two_std, n = matrices["mix"]
    assert n == 3 and mean[2, 1, 1] == pytest.approx(8.0) and two_std[2, 1, 1] == pytest.approx(2 * np.std([-1, 0, 1]))
    assert matrices["vdn"][0][2, 1, 1] == pytest.approx(6.5)
    figures.didactic_figure(load(tmp_path).runs)  # draws


O2O_SPEC = """
name: o2o
fixed: {task: 2ant, dataset: omiga/mamujoco/2ant/Medium, mode: offline_to_online, num_updates: 1000, online_updates: 1000}
grid: {decomposition: [mix, vdn], extraction: [brac, awr]}
seeds: 2
"""


def test_offline_to_online_marks_the_switch_and_discrete_bars_span_seeds(tmp_path):
    path = tmp_path / "o2o.yaml"
    path.write_text(O2O_SPEC)
    write_synthetic_store(tmp_path / "store", expand(load_spec(path)), lambda c: 0.5 + 0.1 * c.seed)
    results = load(tmp_path / "store")
    fig = curve_figures.offline_to_online_figure(results.runs, results.curves)
    switch = [line for line in fig.axes[0].lines if line.get_linestyle() == "--" and line.get_color() == "black"]
    assert len(switch) == 1 and switch[0].get_xdata()[0] == pytest.approx(0.5)  # 1000 offline of 2000 updates
    table = scores.cells(scores.select(results.runs)).assign(score_kind="normalized return")
    best = table.sort_values("score", ascending=False).drop_duplicates(["task", "dataset", "decomposition"])
    assert np.allclose(best[["score", "score_min", "score_max"]].to_numpy(), [[0.55, 0.5, 0.6]] * 2)  # seeds 0, 1
    figures.discrete_figure(best)  # draws with min-max error bars


def test_value_scale_variants_keep_unlike_runs_apart():
    """Runs that differ in a setting the variant's name does not say (AWR instead of BRAC, a larger
    batch) get a line of their own, not an average with the others."""
    runs = pd.DataFrame(
        {
            "run_id": list("abcde"),
            "decomposition": ["mix", "mix", "mix", "mix", "cen"],
            "normalization": ["svn", "svn", "svn", "svn", "actor"],
            "freeze_mixer": [False, False, False, False, None],
            "extraction": ["brac", "brac", "awr", "brac", "brac"],
            "batch_sequences": [8, 8, 8, 32, 8],
            "seed": [0, 1, 0, 0, 0],
            "status": "ok",
        }
    )
    assert list(curve_figures._variant(runs)) == [
        "mix + SVN",
        "mix + SVN",
        "mix + SVN, extraction=awr",
        "mix + SVN, batch_sequences=32",
        "cen",
    ]
    diagnostics = dict.fromkeys(["q_tot_abs_max", "td_loss_raw", "actor_loss", "grad_norm"], 1.0)
    curves = pd.DataFrame([{"run_id": r, "step": s, **diagnostics} for r in "abcde" for s in (1, 2)])
    fig = curve_figures.svn_figure(runs, curves)
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert labels == ["mix + SVN", "mix + SVN, batch_sequences=32", "mix + SVN, extraction=awr", "cen"]


def test_value_scale_figure_draws_the_mixer_gain_and_the_return_where_runs_log_them():
    runs = pd.DataFrame(
        {"run_id": ["m", "v"], "decomposition": ["mix", "vdn"], "normalization": ["svn", "actor"], "seed": 0, "status": "ok"}
    )
    diagnostics = dict.fromkeys(["q_tot_abs_max", "td_loss_raw", "actor_loss", "grad_norm"], 1.0)
    rows = [{"run_id": r, "step": s, **diagnostics} for r in "mv" for s in (1, 2, 3)]
    for row in rows:
        if row["run_id"] == "m":
            row["mixer_gain_mean"] = float(row["step"])  # vdn has no mixer: no gain column value
        if row["step"] == 3:
            row["eval_return_mean"] = 10.0  # evaluations on some rows only
    fig = curve_figures.svn_figure(runs, pd.DataFrame(rows))
    titles = [ax.get_title() for ax in fig.axes]
    assert len(titles) == 6 and titles[-1] == "evaluation return" and titles[-2].startswith("mixer gain")
    assert len(fig.axes[-2].get_lines()) == 2  # mix only: its mean line and the (empty) diverged-ends marker
    assert [line.get_label() for line in fig.axes[-2].get_lines()][0] == "mix + SVN"
    assert len(fig.axes[-1].get_lines()[0].get_xdata()) == 1  # the return: the evaluated step only
    without = curve_figures.svn_figure(runs, pd.DataFrame(rows).drop(columns=["mixer_gain_mean", "eval_return_mean"]))
    assert len(without.axes) == 4  # earlier stores: the four panels as before


def test_rows_from_before_a_config_field_existed_read_as_its_default():
    """A store whose older rows lack a field added since (NaN) must not split one design in two."""
    from analysis.curve_figures import _other_settings
    from analysis.results import with_config_defaults

    runs = pd.DataFrame({"decomposition": ["mix", "mix"], "seed": [0, 1], "flow_steps": [None, 10], "omiga_alpha": [float("nan"), 10.0]})
    assert (_other_settings(runs) != "").any()  # read raw, the two seeds look like two settings
    filled = with_config_defaults(runs)
    assert filled["flow_steps"].tolist() == [10, 10] and filled["omiga_alpha"].tolist() == [10.0, 10.0]
    assert (_other_settings(filled) == "").all()


def test_growth_table_gives_the_peak_the_final_score_and_the_divergences_per_variant():
    """The value-scale section's table is a stability study's findings: a run that blew up and came
    back is caught by its peak, and scores and divergences are counted per variant over seeds."""
    from analysis.report_figures import _growth

    runs = pd.DataFrame(
        {
            "run_id": ["a", "b", "c"],
            "task": "2ant",
            "mode": "offline",
            "decomposition": ["mix", "mix", "vdn"],
            "normalization": ["none", "none", "actor"],
            "seed": [0, 1, 0],
            "status": ["diverged", "ok", "ok"],
            "eval_normalized_mean": [0.1, 0.5, 0.8],
            "eval_return_mean": [10.0, 50.0, 80.0],
        }
    )
    q = {"a": [1.0, 1e6, 5.0], "b": [1.0, 3.0, 4.0], "c": [2.0, 2.0, 2.0]}
    curves = pd.DataFrame(
        [{"run_id": r, "step": s, "q_tot_abs_max": q[r][i], "td_loss_raw": 1.0} for r in q for i, s in enumerate((1, 2, 3))]
    )
    table = _growth(runs, curves).set_index("variant")
    none = table.loc["mix + " + NORMALIZATIONS.label("none")]
    assert none["q_tot_abs_max peak"] == pytest.approx((1e6 + 3.0) / 2)  # median over seeds of each run's peak
    assert none["q_tot_abs_max last"] == pytest.approx(4.5)
    assert (none["final score mean"], none["final score min"], none["final score max"]) == pytest.approx((0.3, 0.1, 0.5))
    assert none["diverged"] == "1 of 2" and table.loc["vdn", "diverged"] == "0 of 1"
    assert table.loc["vdn", "final score mean"] == pytest.approx(0.8)


def test_value_scale_figure_draws_every_variant_of_a_stability_study_distinguishably():
    """issue 16's arms: four normalizations under two optimizers, three stabilizers, cen and vdn.
    An optimizer swapped in every arm keeps each arm's colour (dotted); a stabilizer gets its own."""
    arms = [("mix", n, o, "none") for n in ("none", "actor", "svn_only", "svn") for o in ("adam", "sgd")]
    arms += [("mix", "svn", "adam", s) for s in ("state_norm", "convex", "gain_penalty")]
    arms += [("cen", "actor", "adam", "none"), ("vdn", "actor", "adam", "none")]
    runs = pd.DataFrame(
        [dict(zip(["decomposition", "normalization", "critic_optimizer", "mixer_stabilizer"], a, strict=True)) for a in arms]
    ).assign(run_id=lambda d: [f"r{i}" for i in d.index], seed=0, status="ok")
    diagnostics = dict.fromkeys(["q_tot_abs_max", "td_loss_raw", "actor_loss", "grad_norm"], 1.0)
    curves = pd.DataFrame([{"run_id": r, "step": s, **diagnostics} for r in runs["run_id"] for s in (1, 2)])
    ax = curve_figures.svn_figure(runs, curves).axes[0]
    drawn = {line.get_label(): (line.get_color(), line.get_linestyle()) for line in ax.get_lines() if line.get_xdata().size}
    assert len(drawn) == len(arms) and len(set(drawn.values())) == len(arms)
    sgd, adam = drawn["mix + SVN, critic_optimizer=sgd"], drawn["mix + SVN"]
    assert sgd[0] == adam[0] and sgd[1] != adam[1]
    assert drawn["mix + SVN, mixer_stabilizer=convex"][0] != adam[0]


def test_a_run_that_diverged_to_nan_is_marked_at_its_last_finite_value():
    runs = pd.DataFrame({"run_id": ["m"], "decomposition": ["mix"], "normalization": ["none"], "seed": 0, "status": "diverged"})
    rows = [
        {"run_id": "m", "step": s, **dict.fromkeys(["q_tot_abs_max", "td_loss_raw", "actor_loss", "grad_norm"], v)}
        for s, v in ((1, 2.0), (2, 300.0), (3, np.nan))
    ]
    marker = curve_figures.svn_figure(runs, pd.DataFrame(rows)).axes[0].get_lines()[-1]
    assert marker.get_label() == "diverged run ends" and list(marker.get_xdata()) == [2] and list(marker.get_ydata()) == [300.0]


def test_the_value_scale_figure_labels_steps_in_thousands_and_marks_a_one_point_series():
    runs = pd.DataFrame({"run_id": ["a", "b"], "decomposition": "mix", "normalization": ["actor", "svn_only"], "seed": 0, "status": "ok"})
    diagnostics = dict.fromkeys(["q_tot_abs_max", "td_loss_raw", "actor_loss", "grad_norm"], 5.0)
    rows = [{"run_id": "a", "step": s, **diagnostics} for s in range(20_000, 200_001, 20_000)]
    rows.append({"run_id": "b", "step": 20_000, **diagnostics})  # svn_only, stopped after one log
    fig = curve_figures.svn_figure(runs, pd.DataFrame(rows))
    fig.canvas.draw()
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_xticklabels() if t.get_text()]
    assert "200K" in labels and all(label == "0" or label.endswith("K") for label in labels), labels
    assert [list(line.get_xdata()) for line in ax.get_lines() if line.get_marker() == "o"] == [[20_000]]


def test_an_algorithm_run_two_ways_is_two_bars_and_a_figure_that_cannot_tell_them_apart_skips(tmp_path):
    """The committed compatibility store holds OMIGA with and without its gradient clip and MAC-Flow
    with the argmax and the softmax Q term (issue 28): the compatibility figure draws each variant;
    the discrete figure, whose cells cannot hold both, skips with the reason instead of failing."""
    from analysis.report import render_report

    summary = render_report("results/compatibility_small", tmp_path / "report")
    assert "compatibility" in summary["rendered"]
    assert "omiga_grad_clip" in summary["why_skipped"]["(d) discrete control"]
    page = (tmp_path / "report" / "index.html").read_text()
    for variant in ("OMIGA (omiga_grad_clip=0.0)", "OMIGA (omiga_grad_clip=1.0)", "MAC-Flow (macflow_discrete_q=argmax)"):
        assert variant in page


def _bars(scores_by_decomposition: dict[str, float], task: str = "t") -> pd.DataFrame:
    rows = [
        {"task": task, "decomposition": d, "value_learning": "td", "extraction": "brac", "score": v, "complete": True}
        for d, v in scores_by_decomposition.items()
    ]
    return pd.DataFrame(rows).assign(datasets=1, score_kind="normalized return")


def test_values_equal_at_two_decimals_tie_and_the_next_ranks_after_them():
    bars = _bars({"cen": 0.4043, "mix": 0.4016, "vdn": 0.3923, "dec": 0.4450})  # cen and mix both read 0.40
    ranks = scores.decomposition_ranks(bars).set_index("decomposition")["rank"]
    assert ranks.to_dict() == {"cen": 2, "mix": 2, "vdn": 4, "dec": 1}
    assert scores.times_placed(bars, "mix") == {"best": 0, "runner_up": 1, "best_or_runner_up": 1, "configurations": 1}
    tied_best = scores.decomposition_ranks(_bars({"cen": 8.0, "mix": 8.0, "vdn": 7.0})).set_index("decomposition")["rank"]
    assert tied_best.to_dict() == {"cen": 1, "mix": 1, "vdn": 3}  # two best: no runner-up


def test_the_paper_count_skips_a_configuration_where_some_decomposition_has_not_completed():
    whole = _bars({"cen": 0.5, "mix": 0.6, "vdn": 0.4}, task="a")
    partial = _bars({"cen": 0.5, "mix": 0.6, "vdn": float("nan")}, task="b").assign(complete=[True, True, False])
    placed = scores.times_placed(pd.concat([whole, partial], ignore_index=True), "mix")
    assert placed == {"best": 1, "runner_up": 0, "best_or_runner_up": 1, "configurations": 1}


def test_the_main_figure_marks_ties_and_its_legend_lists_only_what_it_draws():
    bars = _bars({"cen": 8.0, "mix": 8.0, "vdn": 7.0, "dec": 6.0})
    bars["rank"] = scores.decomposition_ranks(bars)["rank"]
    fig = figures.main_figure(bars, scores.marginal(bars, "extraction"), scores.marginal(bars, "value_learning"))
    main = fig.subfigs[0].axes[0]
    assert sorted(t.get_text() for t in main.texts if t.get_gid() == "value") == ["8.00 tie", "8.00 tie"]
    (legend,) = fig.legends
    assert [t.get_text() for t in legend.get_texts()] == ["best", "other"]  # no runner-up, n/a or incomplete drawn
    top = main.get_ylim()[1]
    assert all(p.get_height() < top for p in main.patches)  # room above the tallest bar for its label


def test_every_option_keeps_its_colour_in_every_figure():
    from recipe.options import AXES

    for axis, registry in AXES.items():
        colours = [figures.option_colour(axis, name) for name in registry.names()]
        assert len(set(colours)) == len(colours), f"{axis}: two options share a colour"
    assert figures.option_colour("extraction", "brac") != figures.option_colour("extraction", "awr")


def test_learning_curves_label_long_horizons_in_thousands_and_mark_a_one_evaluation_run():
    runs = pd.DataFrame(
        {"run_id": ["a", "b"], "task": "2ant", "dataset": "expert", "decomposition": "mix", "value_learning": "td", "extraction": "brac"}
    ).assign(normalization=["actor", "svn_only"])
    curves = pd.DataFrame(
        {
            "run_id": ["a"] * 10 + ["b"],
            "step": [*range(20_000, 200_001, 20_000), 20_000],
            "eval_normalized_mean": [0.9] * 10 + [0.1],
            "eval_return_mean": [2800.0] * 10 + [300.0],
        }
    )
    fig = curve_figures.learning_curves_figure(runs, curves, by=["decomposition", "normalization"])
    ax = fig.axes[0]
    fig.canvas.draw()
    labels = [t.get_text() for t in ax.get_xticklabels() if t.get_text()]
    assert "200K" in labels and all(label == "0" or label.endswith("K") for label in labels), labels  # not 200000: they ran together
    marked = [line for line in ax.get_lines() if line.get_marker() == "o"]
    assert len(marked) == 1 and list(marked[0].get_xdata()) == [20_000] and list(marked[0].get_ydata()) == [0.1]
    assert fig.legends and len(fig.legends[0].get_texts()) == 2
