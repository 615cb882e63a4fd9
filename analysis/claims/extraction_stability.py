"""BRAC degrades over long training where AWR holds (the paper's "sharp degradation" of BRAC).

The statistic, fixed before the run (issue 40): per run, the drop from its best evaluation during
training to its last (normalized score); per (task, dataset, decomposition, value learning) at the
chosen hyperparameters, BRAC's mean drop over seeds minus AWR's; the mean over those pairs, with
its interval over the seeds resampled within each cell."""

from __future__ import annotations

import numpy as np

from analysis import ranking, scores
from analysis.claims.base import Claim, Measure, Needs, NotTested, Study, beyond, interval, register

PAIR = ["task", "dataset", "decomposition", "value_learning"]


@register
class ExtractionStability(Claim):
    name = "extraction_stability"
    statement = "BRAC degrades over long training, AWR holds"
    statistic = "BRAC's drop from its best evaluation to its last minus AWR's, mean over seeds and matched configurations"
    paper = "BRAC drops, AWR holds (above 0)"
    null = 0.0
    needs = Needs(horizon=0.1, seeds=3)

    @classmethod
    def measure(cls, study: Study) -> Measure | NotTested:
        runs = study.design
        if not {"brac", "awr"} <= set(runs["extraction"]):
            return NotTested("it needs BRAC and AWR runs", absent=True)
        if short := cls.check_scale(runs):
            return short
        try:
            chosen = scores.select(scores.recipe_runs(runs))
        except ValueError as exc:
            return NotTested(str(exc), absent=True, runs=runs)
        chosen = chosen.assign(drop=chosen["best_eval_normalized_mean"] - chosen["eval_normalized_mean"]).dropna(subset=["drop"])
        rng = ranking._rng(study.seed, cls.name)
        points, parts = [], []
        for _, group in chosen.groupby(PAIR, sort=True):
            arms = [group.loc[group["extraction"] == e, "drop"].to_numpy(float) for e in ("brac", "awr")]
            if not all(len(a) for a in arms):
                continue
            points.append(arms[0].mean() - arms[1].mean())
            draws = [a[rng.integers(0, len(a), (study.resamples, len(a)))].mean(axis=1) for a in arms]
            parts.append(draws[0] - draws[1])
        if not points:
            return NotTested("no configuration with both BRAC and AWR", absent=True, runs=runs)
        samples = np.stack(parts, axis=1)
        low, high = interval(samples.mean(axis=1))
        detail = f"BRAC drops more in {sum(p > 0 for p in points)} of {len(points)}"
        resolved = sum(beyond(samples[:, k], 0.0) for k in range(len(points)))
        return Measure(float(np.mean(points)), low, high, resolved, len(points), detail, runs)
