"""Value learning (TD, SARSA, IQL) matters least: its differences are modest beside decomposition's and extraction's."""

from __future__ import annotations

import numpy as np

from analysis.claims.base import Claim, Measure, Needs, NotTested, Study, interval, register

AXES = ("decomposition", "value_learning", "extraction")


def effect(bars, samples: np.ndarray, axis: str) -> np.ndarray:
    """An axis's effect per resample: over the configurations of the other axes (complete bars), the
    mean absolute difference between its options' bars (every pair: comparable across option counts)."""
    others = ["task", *[a for a in AXES if a != axis]]
    parts = []
    for _, idx in bars[bars["complete"]].groupby(others).indices.items():
        rows = bars.index[bars["complete"]][idx]
        if len(rows) > 1:
            v = samples[:, rows]
            parts.append(np.abs(v[:, :, None] - v[:, None, :]).sum(axis=(1, 2)) / (len(rows) * (len(rows) - 1)))
    return np.mean(parts, axis=0) if parts else np.full(samples.shape[0], np.nan)


@register
class ValueLearningLeast(Claim):
    name = "value_learning_least"
    statement = "Value learning (IQL, SARSA, TD) matters least: its differences are modest beside decomposition and extraction"
    statistic = "value learning's effect minus the smaller of decomposition's and extraction's (effect: mean |bar gap| between options)"
    paper = "modest, not a dominant factor (below 0)"
    null = 0.0
    direction = -1
    needs = Needs(horizon=0.01, seeds=2)

    @classmethod
    def measure(cls, study: Study) -> Measure | NotTested:
        runs = study.design
        thin = [a for a in AXES if runs[a].nunique() < 2] if len(runs) else list(AXES)
        if thin:
            return NotTested(f"{', '.join(thin)} has one option here; it needs every axis varied", absent=True)
        if short := cls.check_scale(runs):
            return short
        try:
            d = study.draws(runs)
        except ValueError as exc:
            return NotTested(str(exc), absent=True, runs=runs)  # a stability study's arms, not a design space
        bars = d.bars.reset_index(drop=True)
        point = bars["score"].to_numpy()[None]
        stat = {a: effect(bars, d.samples, a) for a in AXES}
        at = {a: float(effect(bars, point, a)[0]) for a in AXES}
        samples = stat["value_learning"] - np.minimum(stat["decomposition"], stat["extraction"])
        low, high = interval(samples)
        value = at["value_learning"] - min(at["decomposition"], at["extraction"])
        detail = ", ".join(f"{a.replace('_', ' ')} {at[a]:.3f}" for a in AXES)
        return Measure(value, low, high, int(high < 0 or low > 0), 1, f"effects: {detail}", runs)
