"""The paper's count: Mix is best or runner-up among the decompositions in 17 of 24 configurations."""

from __future__ import annotations

from analysis import ranking
from analysis.claims.base import Claim, Measure, Needs, NotTested, Study, interval, register


def unrounded(bars) -> int:
    """The count on unrounded values (no two-decimal ties), over the configurations where every decomposition completed."""
    config = ["task", "value_learning", "extraction"]
    whole = bars[bars.groupby(config)["complete"].transform("all")]
    ahead = whole.groupby(config)["score"].rank(ascending=False, method="min")
    return int(((whole["decomposition"] == "mix") & (ahead <= 2)).sum())


@register
class MixCount(Claim):
    name = "mix_count"
    statement = "Mix is best or runner-up among the value decompositions"
    statistic = "share of configurations (task x value learning x extraction) where Mix is best or runner-up"
    paper = "17 of 24 (0.71)"
    null = 0.5  # top 2 of 4 by chance; 2 / k for k decompositions (null_for)
    needs = Needs(horizon=0.01, seeds=2)

    @classmethod
    def null_for(cls, study: Study) -> float:
        k = study.design["decomposition"].nunique()
        return 2 / k if k else cls.null

    @classmethod
    def measure(cls, study: Study) -> Measure | NotTested:
        runs = study.design
        present = set(runs["decomposition"])
        if not present:
            return NotTested("no offline continuous-control runs with normalized scores", absent=True)
        if "mix" not in present or len(present) < 3:
            return NotTested(f"decompositions {sorted(present) or 'none'}; it needs Mix and at least two others", absent=True)
        if short := cls.check_scale(runs):
            return short
        try:
            placed = ranking.placed(study.draws(runs), "mix")
        except ValueError as exc:  # runs that differ in more than the design axes (a stability study's arms)
            return NotTested(str(exc), absent=True, runs=runs)  # a stability study's arms, not a design space
        n = placed["configurations"]
        if not n:
            return NotTested("no configuration where every decomposition completed", runs=runs)
        low, high = interval(placed["samples"] / n)
        count = placed["best_or_runner_up"]
        detail = f"{count} of {n} (best in {placed['best']}); 95% interval [{placed['low']:.0f}, {placed['high']:.0f}]"
        detail += f"; {unrounded(study.draws(runs).bars)} of {n} on unrounded values"
        return Measure(count / n, low, high, placed["resolved"], n, detail, runs)
