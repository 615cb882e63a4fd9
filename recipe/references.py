"""Normalized score = (J - min) / (max - min), with one reference table per task.

The paper's references (appendix "Normalized score"): for MA-MuJoCo min is the lowest
Medium-Replay episode return and max the highest Expert episode return of the OMIGA datasets;
simple_spread uses the values of prior work. Datasets this project builds add their own with
`register_reference` (the same rule over their own episodes).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Reference:
    min: float
    max: float
    source: str


REFERENCES: dict[str, Reference] = {
    "2ant": Reference(895.37, 2124.15, "paper (OMIGA Medium-Replay min, Expert max)"),
    "3hopper": Reference(70.75, 3762.68, "paper (OMIGA Medium-Replay min, Expert max)"),
    "6halfcheetah": Reference(-198.76, 3866.08, "paper (OMIGA Medium-Replay min, Expert max)"),
    "simple_spread": Reference(159.8, 516.8, "paper (prior work's MPE Spread references)"),
}


def register_reference(key: str, min_return: float, max_return: float, source: str) -> None:
    if not max_return > min_return:
        raise ValueError(f"reference for '{key}': max ({max_return}) must exceed min ({min_return})")
    REFERENCES[key] = Reference(float(min_return), float(max_return), source)


def normalized_score(key: str, episode_return: float) -> float | None:
    """None where the task has no reference (the two-step game, a new scenario)."""
    ref = REFERENCES.get(key)
    return None if ref is None else (episode_return - ref.min) / (ref.max - ref.min)
