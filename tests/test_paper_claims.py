"""The paper's claims as code (analysis/claims/, `recipe claims`): each claim's verdict on synthetic
stores built to agree, to disagree and to be unresolved; the committed design space's count against
its hand recomputation; and the README's findings table, which must be what `recipe claims` says."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from analysis.claims import CLAIMS, committed_stores, evaluate, load_study, readme_block
from analysis.claims.base import AGREES, DISAGREES, NOT_TESTED, UNRESOLVED
from analysis.synthetic import write_synthetic_store
from recipe.cli import main
from recipe.config import RunConfig

ROOT = Path(__file__).resolve().parents[1]
DESIGN = dict(task="2ant", dataset="omiga/mamujoco/2ant/Expert", mode="offline", num_updates=10_000, alpha=1.0)


def noise(cfg: RunConfig, width: float) -> float:
    """The seed's offset in a fixed pseudo-random order of (width, 0, -width) per cell: every cell's
    mean is exactly its base, so no option is ahead, yet the seeds spread."""
    cell = cfg.model_copy(update={"seed": 0}).run_id()
    orders = ((0, 1, 2), (0, 2, 1), (1, 0, 2), (1, 2, 0), (2, 0, 1), (2, 1, 0))
    order = orders[int(hashlib.sha256(cell.encode()).hexdigest()[:8], 16) % 6]
    return (width, 0.0, -width)[order[cfg.seed % 3]]


def design_configs(seeds: int = 3) -> list[RunConfig]:
    return [
        RunConfig(**DESIGN, decomposition=d, value_learning=v, extraction=e, seed=s)
        for d in ("cen", "mix", "vdn", "dec")
        for v in ("td", "sarsa", "iql")
        for e in ("brac", "awr")
        for s in range(seeds)
    ]


def verdicts(tmp_path, configs, score, name="store", **kwargs) -> dict[str, dict]:
    root = write_synthetic_store(tmp_path / name, configs, score, **kwargs)
    return {row["claim"]: row for row in evaluate(load_study(root, resamples=1000))}


D = {"cen": 0.3, "mix": 0.5, "vdn": 0.2, "dec": 0.1}
V = {"td": 0.0, "sarsa": 0.01, "iql": 0.02}
E = {"brac": 0.0, "awr": 0.2}


@pytest.mark.parametrize(
    ("case", "score", "expected"),
    [
        ("agree", lambda c: D[c.decomposition] + V[c.value_learning] + E[c.extraction], (AGREES, AGREES, AGREES)),
        (
            "disagree",  # mix last, BRAC ahead, value learning the largest effect
            lambda c: (
                {"cen": 0.3, "mix": 0.1, "vdn": 0.3, "dec": 0.3}[c.decomposition]
                + {"td": 0.0, "sarsa": 0.5, "iql": 1.0}[c.value_learning]
                + {"brac": 0.1, "awr": 0.0}[c.extraction]
            ),
            (DISAGREES, DISAGREES, DISAGREES),
        ),
        ("unresolved", lambda c: 0.5 + noise(c, 0.2), (UNRESOLVED, UNRESOLVED, UNRESOLVED)),
    ],
)
def test_the_design_space_claims_follow_the_verdict_rule(tmp_path, case, score, expected):
    got = verdicts(tmp_path, design_configs(), score)
    assert (got["mix_count"]["verdict"], got["awr_vs_brac"]["verdict"], got["value_learning_least"]["verdict"]) == expected
    assert got["mix_count"]["null"] == 0.5  # top 2 of 4 by chance
    if case == "agree":
        assert got["mix_count"]["value"] == 1.0 and got["mix_count"]["resolved"] == 6 and got["mix_count"]["parts"] == 6


def test_a_short_or_single_seed_design_is_not_tested_at_this_scale(tmp_path):
    short = [c.model_copy(update={"num_updates": 1000}) for c in design_configs()]
    got = verdicts(tmp_path, short, lambda c: D[c.decomposition], name="short")
    assert got["mix_count"]["verdict"] == NOT_TESTED and "it needs 1%" in got["mix_count"]["detail"]
    one = verdicts(tmp_path, design_configs(seeds=1), lambda c: D[c.decomposition], name="one")
    assert one["mix_count"]["verdict"] == NOT_TESTED and "seed" in one["mix_count"]["detail"]
    assert not one["mix_count"]["absent"]  # too small, not absent: the README lists it


GAME = dict(task="two_step_game", dataset="uniform", mode="offline", value_learning="td", extraction="brac")


@pytest.mark.parametrize(
    ("payoff", "expected"),
    [
        ({"mix": lambda s: 8.0, "vdn": lambda s: 7.0}, AGREES),
        ({"mix": lambda s: 7.0, "vdn": lambda s: 8.0}, DISAGREES),
        ({"mix": lambda s: 7.0 + (s % 2), "vdn": lambda s: 7.0 + ((s + 1) % 2)}, UNRESOLVED),
    ],
)
def test_the_didactic_claim(tmp_path, payoff, expected):
    configs = [RunConfig(**GAME, decomposition=d, seed=s) for d in ("mix", "vdn") for s in range(4)]
    # the synthetic final evaluation is the best minus FINAL_DROP; the claim reads the final greedy return
    got = verdicts(tmp_path, configs, lambda c: payoff[c.decomposition](c.seed) + 0.05)
    assert got["didactic"]["verdict"] == expected
    if expected == AGREES:
        assert got["didactic"]["value"] == pytest.approx(1.0)


def _with_peaks(root: Path, peak) -> None:
    """Rewrite a synthetic store's max |Q_tot| curve so each run peaks at peak(run_id's config)."""
    runs = pq.read_table(root / "runs" / "part-synthetic.parquet").to_pandas().set_index("run_id")
    path = root / "curves" / "part-synthetic.parquet"
    curves = pq.read_table(path).to_pandas()
    curves["q_tot_abs_max"] = [peak(runs.loc[r, "normalization"], runs.loc[r, "seed"]) for r in curves["run_id"]]
    pq.write_table(pa.Table.from_pandas(curves, preserve_index=False), path)


@pytest.mark.parametrize(
    ("peak", "expected"),
    [
        (lambda norm, seed: 1e5 if norm == "none" else 100.0, AGREES),
        (lambda norm, seed: 100.0 if norm == "none" else 1e5, DISAGREES),
        (lambda norm, seed: 100.0 * (10 if (seed + (norm == "none")) % 2 else 1), UNRESOLVED),
    ],
)
def test_the_svn_claim(tmp_path, peak, expected):
    configs = [
        RunConfig(**{**DESIGN, "num_updates": 10_000}, decomposition="mix", value_learning="td", extraction="brac", normalization=n, seed=s)
        for n in ("none", "svn")
        for s in range(4)
    ]
    root = write_synthetic_store(tmp_path / "svn", configs, lambda c: 0.5)
    _with_peaks(root, peak)
    got = {row["claim"]: row for row in evaluate(load_study(root, resamples=1000))}
    assert got["svn_bounds"]["verdict"] == expected


def test_every_claim_declares_what_the_json_and_the_readme_show():
    for claim in CLAIMS.values():
        assert claim.statement and claim.statistic and claim.paper and claim.direction in (1, -1)


def test_recipe_claims_json_gives_the_design_space_count_with_its_interval(capsys, tmp_path):
    # its first 3 seeds (issue 40 adds seeds where the ranking is unresolved): the spec as it was, seeds: 3
    spec = (ROOT / "sweeps/small/design_space_10x.yaml").read_text().split("\nseeds:")[0] + "\nseeds: 3\n"
    (tmp_path / "design_space_10x.yaml").write_text(spec)
    assert main(["claims", str(ROOT / "results/design_space_10x"), "--spec", str(tmp_path / "design_space_10x.yaml"), "--json"]) == 0
    rows = {r["claim"]: r for r in json.loads(capsys.readouterr().out.strip().splitlines()[-1])["claims"]}
    mix = rows["mix_count"]
    assert set(mix) >= {"claim", "statistic", "value", "low", "high", "paper", "verdict", "scale", "seeds", "resolved"}
    # by hand: 13 of 18 at two decimals (12 unrounded); seeds resampled within each cell, selection redone: [9, 14]
    assert mix["value"] == pytest.approx(13 / 18) and "12 of 18 on unrounded values" in mix["detail"]
    assert (round(mix["low"] * 18), round(mix["high"] * 18)) == (9, 14)
    assert mix["verdict"] == UNRESOLVED  # the interval holds the null of 0.5 (top 2 of 4 by chance)
    assert mix["seeds"] == "3" and "2.0% of the paper's" in mix["scale"]


def test_crossfit_is_refused_in_one_line_where_a_cell_has_one_seed(tmp_path, capsys):
    root = write_synthetic_store(tmp_path / "one", design_configs(seeds=1), lambda c: 0.5)
    assert main(["claims", str(root), "--selection", "crossfit"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "one seed" in err[0]


def test_the_readme_findings_table_is_what_recipe_claims_says():
    text = (ROOT / "README.md").read_text()
    block = readme_block(committed_stores(ROOT / "results"))
    stored = text[text.index(block.splitlines()[0]) :].split("<!-- claims: end -->")[0] + "<!-- claims: end -->"
    assert stored == block, "README's claims table is stale: run `recipe claims --readme README.md`"


def _with_final(root: Path, final) -> None:
    """Rewrite a synthetic store's final evaluation: final(config row) = the last normalized score."""
    path = root / "runs" / "part-synthetic.parquet"
    runs = pq.read_table(path).to_pandas()
    runs["eval_normalized_mean"] = [final(row) for row in runs.itertuples()]
    pq.write_table(pa.Table.from_pandas(runs, preserve_index=False), path)


@pytest.mark.parametrize(
    ("drop", "expected"),
    [
        ({"brac": lambda s: 0.3, "awr": lambda s: 0.0}, AGREES),
        ({"brac": lambda s: 0.0, "awr": lambda s: 0.3}, DISAGREES),
        ({"brac": lambda s: (0.0, 0.1, 0.2)[s % 3], "awr": lambda s: (0.2, 0.1, 0.0)[s % 3]}, UNRESOLVED),
    ],
)
def test_the_extraction_stability_claim_reads_the_drop_from_best_to_last(tmp_path, drop, expected):
    configs = [
        RunConfig(**{**DESIGN, "num_updates": 50_000}, decomposition=d, value_learning="td", extraction=e, seed=s)
        for d in ("mix", "vdn")
        for e in ("brac", "awr")
        for s in range(3)
    ]
    root = write_synthetic_store(tmp_path / "long", configs, lambda c: 0.8)
    _with_final(root, lambda row: 0.8 - drop[row.extraction](row.seed))
    got = {row["claim"]: row for row in evaluate(load_study(root, resamples=1000))}
    assert got["extraction_stability"]["verdict"] == expected
    short = write_synthetic_store(tmp_path / "short", [c.model_copy(update={"num_updates": 10_000}) for c in configs], lambda c: 0.8)
    assert {r["claim"]: r for r in evaluate(load_study(short))}["extraction_stability"]["verdict"] == NOT_TESTED
