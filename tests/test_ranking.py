"""Rank confidence (analysis/ranking.py) against cases small enough to compute by hand: the
bootstrap of two seeds per cell, the whole selection redone on each resample, and crossfit."""

from __future__ import annotations

import numpy as np
import pytest

from analysis import figures, load, ranking, scores
from analysis.report import render_report
from analysis.synthetic import write_synthetic_store
from recipe.config import RunConfig

BASE = dict(task="2ant", dataset="omiga/mamujoco/2ant/Expert", mode="offline", value_learning="td", extraction="brac", num_updates=5000)

# Per (decomposition, alpha): the two seeds' best normalized scores.
#   mix: alpha 0.3 -> [0.9, 0.1], alpha 1.0 -> [0.4, 0.4];  vdn: alpha 0.3 -> [0.45, 0.45], alpha 1.0 -> [0.0, 0.0]
# In-sample: mix = max(0.5, 0.4) = 0.5 beats vdn 0.45. A resample of mix's alpha-0.3 cell has mean 0.9, 0.5
# or 0.1 with probability 1/4, 1/2, 1/4 (its 4 equally likely draws); alpha 1.0 is always 0.4; so mix's bar
# is 0.9, 0.5, 0.4 with 1/4, 1/2, 1/4, and P(mix best) = P(bar > 0.45) = 3/4.
# Crossfit: mix seed 0 takes seed 1's choice (alpha 1.0: 0.4 > 0.1) and scores 0.4; seed 1 takes seed 0's
# (alpha 0.3: 0.9 > 0.4) and scores 0.1: mix = 0.25; vdn = 0.45 either way. Crossfit reverses the order.
SCORES = {("mix", 0.3): [0.9, 0.1], ("mix", 1.0): [0.4, 0.4], ("vdn", 0.3): [0.45, 0.45], ("vdn", 1.0): [0.0, 0.0]}


@pytest.fixture(scope="module")
def hand(tmp_path_factory):
    configs = [RunConfig(**BASE, decomposition=d, alpha=a, seed=s) for (d, a) in SCORES for s in (0, 1)]
    root = write_synthetic_store(tmp_path_factory.mktemp("hand"), configs, lambda c: SCORES[(c.decomposition, c.alpha)][c.seed])
    return load(root).runs


def _bar(d: ranking.Draws, decomposition: str) -> int:
    return int(np.flatnonzero(d.bars["decomposition"].to_numpy() == decomposition)[0])


def test_the_point_bars_are_the_main_figures_and_the_resampled_ones_take_the_hand_computed_values(hand):
    d = ranking.draws(hand, resamples=20_000, seed=3)
    assert np.allclose(d.bars["score"], scores.main_bars(hand)["score"])
    mix = d.samples[:, _bar(d, "mix")]
    assert set(np.round(mix, 6)) == {0.9, 0.5, 0.4}  # the selection redone: max over alpha of each resample's means
    shares = {v: (np.isclose(mix, v)).mean() for v in (0.9, 0.5, 0.4)}
    assert shares == pytest.approx({0.9: 0.25, 0.5: 0.5, 0.4: 0.25}, abs=0.015)
    assert np.allclose(d.samples[:, _bar(d, "vdn")], 0.45)
    probabilities = ranking.rank_probabilities(d, ["task"]).set_index("decomposition")
    assert probabilities.at["mix", "p_best"] == pytest.approx(0.75, abs=0.015)
    assert probabilities.at["vdn", "p_best"] == pytest.approx(0.25, abs=0.015)
    assert (probabilities["p_top2"] == 1.0).all()  # two options: both are always in the top 2


def test_the_draws_are_seeded_and_reproducible(hand):
    a, b, c = (ranking.draws(hand, resamples=500, seed=s) for s in (1, 1, 2))
    assert np.array_equal(a.samples, b.samples) and not np.array_equal(a.samples, c.samples)


def test_crossfit_scores_each_seed_at_the_other_seeds_choice(hand):
    table = ranking.crossfit(hand).set_index(["decomposition", "seed"])
    assert table.loc[("mix", 0), "alpha"] == 1.0 and table.loc[("mix", 0), "score"] == pytest.approx(0.4)
    assert table.loc[("mix", 1), "alpha"] == 0.3 and table.loc[("mix", 1), "score"] == pytest.approx(0.1)
    assert table.loc[("vdn", 0), "score"] == table.loc[("vdn", 1), "score"] == pytest.approx(0.45)
    d = ranking.draws(hand, "crossfit", resamples=200)
    bars = d.bars.set_index("decomposition")
    assert bars.at["mix", "score"] == pytest.approx(0.25) and bars.at["vdn", "score"] == pytest.approx(0.45)
    assert bars.at["vdn", "rank"] == 1  # in-sample, mix is best: the peeking was its lead


def test_crossfit_is_refused_where_a_cell_has_one_seed(hand):
    with pytest.raises(ValueError, match="has one seed"):
        ranking.crossfit(hand[hand["seed"] == 0])


def test_the_papers_count_has_an_interval_and_counts_resolved_configurations(tmp_path):
    # mix is clearly ahead in one configuration (td), level with vdn and cen within the seeds' noise in the other (sarsa)
    noise = {0: 0.2, 1: -0.2, 2: 0.0}
    base = {"mix": 0.5, "cen": 0.3, "vdn": 0.1}

    def score(c):
        if c.value_learning == "td":
            return base[c.decomposition]
        return 0.4 + noise[(c.seed + ["mix", "cen", "vdn"].index(c.decomposition)) % 3]

    configs = [
        RunConfig(**{**BASE, "value_learning": v}, decomposition=d, alpha=1.0, seed=s)
        for v in ("td", "sarsa")
        for d in base
        for s in range(3)
    ]
    runs = load(write_synthetic_store(tmp_path, configs, score)).runs
    placed = ranking.placed(ranking.draws(runs, resamples=2000), "mix")
    assert placed["configurations"] == 2 and placed["resolved"] == 1
    per = placed["per_configuration"].set_index("value_learning")
    assert per.at["td", "p_best"] == 1.0 and per.at["td", "resolved"]
    assert 0.05 < per.at["sarsa", "p_top2"] < 0.95
    assert placed["low"] == 1 and placed["high"] == 2


def test_the_main_figure_writes_each_marks_probability_and_draws_an_unresolved_one_lighter(hand, tmp_path):
    d = ranking.draws(hand, resamples=2000)
    fig = figures.main_figure(
        ranking.rank_probabilities(d, ["task"]),
        ranking.rank_probabilities(ranking.marginal(d, "extraction"), ["task"]),
        ranking.rank_probabilities(ranking.marginal(d, "value_learning"), ["task"]),
    )
    main = fig.subfigs[0].axes[0]
    labels = sorted(t.get_text() for t in main.texts if t.get_gid() == "value")
    assert labels == ["0.45 top-2 1.00", "0.50 best 0.75"]
    gids = {p.get_gid() for p in main.patches}
    assert "rank1_unresolved" in gids and "rank2" in gids  # P(best) 0.75 < 0.95; P(top 2) = 1
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert any("unresolved" in t for t in legend)


def test_the_report_shows_both_selections_labelled(tmp_path):
    summary = render_report(_store(tmp_path), tmp_path / "report", resamples=300)
    assert {"main", "main_crossfit"} <= set(summary["rendered"])
    page = (tmp_path / "report" / "index.html").read_text()
    assert "in-sample, the paper" in page and "crossfit: each seed is scored" in page


def _store(tmp_path):
    configs = [RunConfig(**BASE, decomposition=d, alpha=a, seed=s) for (d, a) in SCORES for s in (0, 1)]
    return write_synthetic_store(tmp_path / "store", configs, lambda c: SCORES[(c.decomposition, c.alpha)][c.seed])


def test_resolutions_tell_an_order_a_tie_and_an_open_question_apart(tmp_path):
    spread = {0: 0.1, 1: -0.1, 2: 0.05, 3: -0.05}

    def score(c):
        if c.value_learning == "td":  # mix ahead on every seed
            return {"mix": 0.8, "vdn": 0.7}[c.decomposition]
        if c.value_learning == "sarsa":  # equal on every seed
            return 0.7
        return 0.5 + spread[(c.seed + (c.decomposition == "mix")) % 4]  # iql: level, with noise

    configs = [
        RunConfig(**{**BASE, "value_learning": v}, decomposition=d, alpha=1.0, seed=s)
        for v in ("td", "sarsa", "iql")
        for d in ("mix", "vdn")
        for s in range(4)
    ]
    runs = load(write_synthetic_store(tmp_path, configs, score)).runs
    states = ranking.resolutions(runs, "decomposition", ["value_learning"]).set_index("value_learning")
    assert states["state"].to_dict() == {"iql": "unresolved", "sarsa": "tie", "td": "resolved"}
    assert (states["seeds"] == 4).all()
    # each configuration's state depends only on its own rows
    alone = ranking.resolutions(runs[runs["value_learning"] == "td"], "decomposition", ["value_learning"])
    assert alone["state"].tolist() == ["resolved"]
