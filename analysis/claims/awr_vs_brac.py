"""AWR yields more stable and reliable results than BRAC across decompositions and value learning."""

from __future__ import annotations

from analysis.claims.base import Claim, Measure, Needs, NotTested, Study, beyond, interval, paired, register


@register
class AwrVsBrac(Claim):
    name = "awr_vs_brac"
    statement = "AWR yields more stable and reliable results than BRAC"
    statistic = "mean over configurations (task x decomposition x value learning) of AWR's bar minus BRAC's"
    paper = "AWR ahead (no number given)"
    null = 0.0
    needs = Needs(horizon=0.01, seeds=2)

    @classmethod
    def measure(cls, study: Study) -> Measure | NotTested:
        runs = study.design
        if short := cls.check_scale(runs):
            return short
        if not {"awr", "brac"} <= set(runs["extraction"]):
            return NotTested(f"extraction {sorted(set(runs['extraction']))}; it needs awr and brac", absent=True)
        try:
            got = paired(study.draws(runs), "extraction", "awr", "brac")
        except ValueError as exc:
            return NotTested(str(exc), absent=True, runs=runs)  # a stability study's arms, not a design space
        if got is None:
            return NotTested("no configuration with both awr and brac complete", runs=runs)
        _, point, samples = got
        low, high = interval(samples.mean(axis=1))
        resolved = sum(beyond(samples[:, k], 0.0) for k in range(samples.shape[1]))
        ahead = int((point > 0).sum())
        return Measure(float(point.mean()), low, high, resolved, len(point), f"AWR ahead in {ahead} of {len(point)}", runs)
