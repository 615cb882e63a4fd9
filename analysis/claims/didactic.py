"""The two-step game: Mix + TD finds the coordinated payoff 8, VDN + TD settles for 7."""

from __future__ import annotations

from analysis.claims.base import Claim, Measure, Needs, NotTested, Study, beyond, interval, paired, register


@register
class Didactic(Claim):
    name = "didactic"
    statement = "On the two-step game, Mix + TD coordinates (payoff 8); VDN + TD cannot (7)"
    statistic = "Mix + TD's final greedy return minus VDN + TD's, mean over seeds (and extractions)"
    paper = "8 against 7 (+1)"
    null = 0.0
    needs = Needs(horizon=0.0, seeds=2)

    @classmethod
    def measure(cls, study: Study) -> Measure | NotTested:
        runs = study.runs[(study.runs["task"] == "two_step_game") & (study.runs["mode"] == "offline")]
        runs = runs[(runs["value_learning"] == "td") & runs["decomposition"].isin(["mix", "vdn"])]
        if set(runs["decomposition"]) != {"mix", "vdn"}:
            return NotTested("no two-step game runs of both Mix + TD and VDN + TD", absent=True)
        if short := cls.check_scale(runs):
            return short
        try:
            d = study.draws(runs, metric="final")  # the greedy policy the run ends with, as the paper's matrices
        except ValueError as exc:
            return NotTested(str(exc), absent=True, runs=runs)  # a stability study's arms, not a design space
        got = paired(d, "decomposition", "mix", "vdn")
        if got is None:
            return NotTested("no extraction with both Mix + TD and VDN + TD complete", runs=runs)
        keys, point, diff = got
        low, high = interval(diff.mean(axis=1))
        score = d.bars.set_index(["decomposition", "extraction"])["score"]
        shown = ", ".join(f"{k[-1]}: Mix {score[('mix', k[-1])]:.2f}, VDN {score[('vdn', k[-1])]:.2f}" for k in keys)
        return Measure(float(point.mean()), low, high, sum(beyond(diff[:, k], 0.0) for k in range(len(keys))), len(keys), shown, runs)
