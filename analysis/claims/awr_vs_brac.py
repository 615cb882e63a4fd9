"""AWR yields more stable and reliable results than BRAC across decompositions and value learning."""

from __future__ import annotations

import numpy as np

from analysis.claims.base import Claim, Measure, Needs, NotTested, Study, beyond, interval, register


def paired(study: Study, axis: str, x: str, y: str):
    """Bars of option x minus option y of `axis`, matched on task and the other design axes (both
    complete): the point differences and their resamples [B, pairs], or a NotTested."""
    runs = study.design
    if not {x, y} <= set(runs[axis]):
        return NotTested(f"{axis} {sorted(set(runs[axis]))}; it needs {x} and {y}", absent=True)
    try:
        d = study.draws(runs)
    except ValueError as exc:
        return NotTested(str(exc), absent=True, runs=runs)  # a stability study's arms, not a design space
    bars = d.bars.reset_index(drop=True)
    others = [c for c in ("task", "decomposition", "value_learning", "extraction") if c != axis]
    index = {tuple(r): i for i, r in enumerate(bars[[*others, axis]].itertuples(index=False))}
    pairs = [
        (index[(*key, x)], index[(*key, y)])
        for key in bars[others].drop_duplicates().itertuples(index=False)
        if (*key, x) in index and (*key, y) in index and bars.loc[index[(*key, x)], "complete"] and bars.loc[index[(*key, y)], "complete"]
    ]
    if not pairs:
        return NotTested(f"no configuration with both {x} and {y} complete", runs=runs)
    i, j = np.array(pairs).T
    return bars["score"].to_numpy()[i] - bars["score"].to_numpy()[j], d.samples[:, i] - d.samples[:, j]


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
        if short := cls.check_scale(study.design):
            return short
        got = paired(study, "extraction", "awr", "brac")
        if isinstance(got, NotTested):
            return got
        point, samples = got
        low, high = interval(samples.mean(axis=1))
        resolved = sum(beyond(samples[:, k], 0.0) for k in range(samples.shape[1]))
        ahead = int((point > 0).sum())
        return Measure(float(point.mean()), low, high, resolved, len(point), f"AWR ahead in {ahead} of {len(point)}", study.design)
