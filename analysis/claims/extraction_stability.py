"""BRAC degrades over long training where AWR holds (the paper's "sharp degradation" of BRAC).

The statistic, fixed before the run: per run, the drop from its best evaluation during
training to its last (normalized score); per (task, dataset, decomposition, value learning) at the
chosen hyperparameters, BRAC's mean drop over seeds minus AWR's; the mean over those pairs, with
its interval over the seeds resampled within each cell."""

from __future__ import annotations

import numpy as np

from analysis import ranking, scores
from analysis.claims.base import Claim, Measure, Needs, NotTested, Study, arm_gaps, beyond, interval, register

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
        groups = chosen.groupby(PAIR, sort=True)
        points, samples = arm_gaps(groups, "drop", "extraction", ("brac", "awr"), ranking._rng(study.seed, cls.name), study.resamples)
        if not len(points):
            return NotTested("no configuration with both BRAC and AWR", absent=True, runs=runs)
        low, high = interval(samples.mean(axis=1))
        detail = f"BRAC drops more in {sum(p > 0 for p in points)} of {len(points)}"
        resolved = sum(beyond(samples[:, k], 0.0) for k in range(len(points)))
        return Measure(float(np.mean(points)), low, high, resolved, len(points), detail, runs)
