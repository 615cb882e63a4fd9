"""Where a Vault's episodes end: its terminal and truncation flags per step after padding is
dropped, runs cut short by the Vault's end, and the rule that reads a family's terminal-flagged
time-limit ends as truncations (recipe/data/vault.py's docstring says which families and why)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from recipe.data.steps import episode_summary


@dataclass(frozen=True)
class TimeLimitEnds:
    """A dataset family that stores time-limit ends as terminals (recipe/data/vault.py's docstring)."""

    episode_limit: int
    final_observation_rows: bool = True  # assumed where no episode reaches the limit


def episode_flags(leaves: dict[str, np.ndarray], rows: int, length: int, time_limit: TimeLimitEnds | None = None) -> dict[str, Any]:
    """terminated/truncated [B*T'] after padding removal, which steps were kept, and counts."""

    def per_agent(key: str) -> np.ndarray:
        if key not in leaves:
            return np.zeros((rows, length, 1), bool)
        return leaves[key].reshape(rows, length, -1) != 0

    term, trunc = per_agent("terminals"), per_agent("truncations")
    mixed = int(((term.any(-1) != term.all(-1)) | (trunc.any(-1) != trunc.all(-1))).sum())
    terminated = term.any(-1)
    truncated = trunc.any(-1) & ~terminated
    valid = np.ones((rows, length), bool)
    mask = leaves.get("infos.mask")
    if mask is not None and mask.size == rows * length:  # one flag per step (not per agent)
        valid = mask.reshape(rows, length) != 0
    last = length - 1 - np.argmax(valid[:, ::-1], axis=1)  # last valid step of each row
    row_end = np.zeros((rows, length), bool)
    has_steps = valid.any(1)
    row_end[np.flatnonzero(has_steps), last[has_steps]] = True
    cut = row_end & ~(terminated | truncated)
    keep = valid.reshape(-1)
    flags = {
        "terminated": terminated.reshape(-1)[keep],
        "truncated": (truncated | cut).reshape(-1)[keep],
        "cut": cut.reshape(-1)[keep],
        "keep": keep,
        "mixed_end_steps": mixed,
        "padding_steps_dropped": int((~keep).sum()),
    }
    if time_limit is not None:
        flags["time_limit_rule"] = (
            time_limit_ends(flags, time_limit) if not trunc.any() else {"applied": False, "why": "the Vault records truncations"}
        )
    return flags


def time_limit_ends(flags: dict[str, Any], rule: TimeLimitEnds) -> dict[str, Any]:
    """Read terminal-flagged time-limit ends as truncations, in place (recipe/data/vault.py's docstring)."""
    term, trunc, cut = flags["terminated"], flags["truncated"], flags["cut"]
    ends = np.flatnonzero(term | trunc)
    starts = np.concatenate([[0], ends[:-1] + 1])
    flagged = term[ends]
    lengths = ends - starts + 1
    limit, longest = rule.episode_limit, int(lengths[flagged].max(initial=0))
    if longest > limit + 1:
        return {"applied": False, "why": f"an episode runs {longest} rows, more than the limit {limit} + 1"}
    final_rows, decided_by = (longest == limit + 1, "episode lengths") if longest >= limit else (rule.final_observation_rows, "layout")
    drop = np.zeros(len(term), bool)
    if final_rows:
        drop[ends[flagged]] = True  # the final-observation rows
        last = ends[flagged] - 1  # the real last steps (-1 where an episode is nothing but that row)
        steps = lengths[flagged] - 1
        real = steps > 0
        term[last[real]] = steps[real] < limit
        trunc[last[real]] = steps[real] == limit
    else:
        full = ends[flagged & (lengths == limit)]
        term[full], trunc[full] = False, True
    positions = np.flatnonzero(flags["keep"])
    flags["keep"][positions[drop]] = False
    flags.update(terminated=term[~drop], truncated=trunc[~drop], cut=cut[~drop])
    return {
        "applied": True,
        "episode_limit": limit,
        "final_observation_rows": bool(final_rows),
        "decided_by": decided_by,
        "final_observation_rows_dropped": int(drop.sum()),
    }


def ends_summary(rewards: np.ndarray, flags: dict[str, Any]) -> dict[str, Any]:
    return {
        **episode_summary(rewards, flags["terminated"], flags["truncated"], unfinished=flags["cut"]),
        "mixed_end_steps": flags["mixed_end_steps"],
        "padding_steps_dropped": flags["padding_steps_dropped"],
        **({"time_limit_rule": flags["time_limit_rule"]} if "time_limit_rule" in flags else {}),
    }
