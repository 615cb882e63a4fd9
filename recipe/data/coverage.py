"""How much of its own state (and state-action) space a dataset visits, for continuous spaces too.

OG-MARL's `analyse_vault` reports the joint SACo: unique (state, joint action) pairs over
transitions. On continuous spaces every float row is unique, so SACo is 1.0 for any dataset and
says nothing; here it is reported for discrete actions only (`saco`), with OG-MARL's OACo (unique
(observation, action) pairs per agent and joint, from their coverage notebooks; `oaco`), beside a
measure that works on both:

**Grid coverage.** Rows (the global state, or the state beside the joint action, flattened) are
standardised per column (a constant column becomes 0), projected on their top `AXES` principal
axes, and each axis is cut into `BINS` equal bins over +-`RANGE` standard deviations along it (rows
further out fall in the end bins). Coverage is how many of the `BINS ** AXES` cells the rows
occupy. A dataset whose states are all one point occupies 1 cell; one spread evenly over that box
occupies most; trajectories on a thin curve (an expert's gait cycle) occupy few. A grid, not
k-means cells: k-means puts its centres where the data is dense, so cells fitted on a dataset are
all occupied by it whatever its spread.

What it is relative to: the standardisation, the axes and the bins' widths are fitted on a seeded
sample of `FIT_ROWS` transitions of a reference: the dataset itself by default (then the
number says how evenly the dataset fills the box of its own spread: two datasets' numbers are not
two shares of one space), or another dataset (`recipe data stats DATASET --cells-from OTHER`):
every dataset measured against one reference shares one grid, so datasets of one task compare.
Cells are counted on a seeded sample of at most `SAMPLE_ROWS` transitions of the dataset, so a
larger dataset of the same distribution does not reach more tail cells by its size alone (a
dataset under that size is counted whole). The top axes hold only part of the variance
(`explained_variance` says how much); the measure ignores the rest.
"""

from __future__ import annotations

import numpy as np

AXES = 3
BINS = 8
RANGE = 3.0
SAMPLE_ROWS = 100_000
FIT_ROWS = 20_000
_CHUNK = 65_536
_FLAT = 1e-6  # an axis with less spread (in standardised units) than this is one bin

METHOD = f"a grid of {BINS} bins per axis over +-{RANGE:g} std of the top {AXES} principal axes of the standardised rows"
SACO = "OG-MARL's joint SACo: unique (state, joint action) pairs / transitions"


def _sample(steps: dict[str, np.ndarray], seed: int) -> dict[str, np.ndarray]:
    """The state [M, S] and the state beside the flattened joint action [M, S + N*A] of at most
    SAMPLE_ROWS seeded transitions (in order)."""
    t = len(steps["state"])
    index = np.arange(t) if t <= SAMPLE_ROWS else np.sort(np.random.default_rng(seed).choice(t, SAMPLE_ROWS, replace=False))
    state = np.asarray(steps["state"], np.float32)[index].reshape(len(index), -1)
    actions = np.asarray(steps["actions"], np.float32)[index].reshape(len(index), -1)
    return {"states": state, "state_actions": np.concatenate([state, actions], axis=1)}


def _fit(rows: np.ndarray, seed: int) -> dict:
    """Standardisation, the top AXES principal axes and their standard deviations, of at most
    FIT_ROWS seeded rows of `rows` [M, D]."""
    if len(rows) > FIT_ROWS:
        rows = rows[np.sort(np.random.default_rng(seed + 1).choice(len(rows), FIT_ROWS, replace=False))]
    rows = rows.astype(np.float64)
    mean = rows.mean(0)
    std = rows.std(0)
    std = np.where(std > 0, std, 1.0)
    z = (rows - mean) / std
    values, vectors = np.linalg.eigh(z.T @ z / max(len(rows), 1))  # ascending
    d = min(AXES, rows.shape[1])
    top = np.argsort(-values, kind="stable")[:d]
    sigma = np.sqrt(np.clip(values[top], 0.0, None))
    total = float(np.clip(values, 0.0, None).sum())
    return {"mean": mean, "std": std, "axes": vectors[:, top], "sigma": sigma,
            "explained_variance": float(sigma @ sigma / total) if total > 0 else 1.0}  # fmt: skip


def _occupied(rows: np.ndarray, frame: dict) -> int:
    """How many grid cells of `frame` the rows [M, D] fall in."""
    sigma = frame["sigma"]
    cells = []
    for start in range(0, len(rows), _CHUNK):
        projected = ((rows[start : start + _CHUNK] - frame["mean"]) / frame["std"]) @ frame["axes"]  # [m, d]
        scaled = projected / np.where(sigma < _FLAT, 1.0, sigma)
        b = np.floor((scaled + RANGE) / (2 * RANGE) * BINS).astype(np.int64).clip(0, BINS - 1)
        b[:, sigma < _FLAT] = BINS // 2
        cells.append(b @ BINS ** np.arange(len(sigma))[::-1])
    return int(len(np.unique(np.concatenate(cells)))) if cells else 0


def saco(steps: dict[str, np.ndarray]) -> float:
    """OG-MARL's joint SACo of one-hot discrete actions: unique (state, joint action) pairs over all
    transitions (their `get_saco`, with the joint action as each agent's action index)."""
    t = len(steps["state"])
    if not t:
        return 0.0
    state = np.ascontiguousarray(steps["state"]).reshape(t, -1)
    joint = np.ascontiguousarray(np.argmax(np.asarray(steps["actions"]), axis=-1).astype(np.int32))  # [T, N]
    _, state_id = np.unique(state.view(np.dtype((np.void, state.dtype.itemsize * state.shape[1]))).ravel(), return_inverse=True)
    _, action_id = np.unique(joint.view(np.dtype((np.void, 4 * joint.shape[1]))).ravel(), return_inverse=True)
    pairs = state_id.ravel().astype(np.int64) * (int(action_id.max()) + 1) + action_id.ravel()
    return len(np.unique(pairs)) / t


def _unique_rows(rows: np.ndarray) -> int:
    rows = np.ascontiguousarray(rows).reshape(len(rows), -1)
    return len(np.unique(rows.view(np.dtype((np.void, rows.dtype.itemsize * rows.shape[1]))).ravel()))


def oaco(steps: dict[str, np.ndarray]) -> dict:
    """OG-MARL's OACo of discrete actions (their coverage notebooks' `get_unique_obs_actions_with_reward`):
    unique (observation, action) pairs over transitions, per agent and joint (every agent's at once)."""
    t = len(steps["obs"])
    if not t:
        return {"per_agent": [], "joint": 0.0}
    obs = np.asarray(steps["obs"], np.float32)  # [T, N, O]
    action = np.argmax(np.asarray(steps["actions"]), axis=-1).astype(np.float32)[..., None]  # [T, N, 1]
    pairs = np.concatenate([obs, action], axis=-1)
    return {"per_agent": [_unique_rows(pairs[:, i]) / t for i in range(pairs.shape[1])], "joint": _unique_rows(pairs) / t}


def coverage(
    steps: dict[str, np.ndarray],
    discrete: bool = False,
    reference: dict[str, np.ndarray] | None = None,
    reference_name: str = "this dataset",
    seed: int = 0,
) -> dict:
    """Grid coverage of the dataset's states and state-actions, the grid fitted on `reference`'s
    steps (default: the dataset's own); with `discrete`, OG-MARL's joint SACo beside it."""
    ours = _sample(steps, seed)
    fitted = ours if reference is None else _sample(reference, seed)
    out = {"method": METHOD, "fitted_on": reference_name, "fit_rows": min(len(fitted["states"]), FIT_ROWS),
           "sample_rows": int(len(ours["states"])), "transitions": int(len(steps["state"])), "seed": seed}  # fmt: skip
    for key in ("states", "state_actions"):
        if fitted[key].shape[1] != ours[key].shape[1]:
            theirs, mine = fitted[key].shape[1], ours[key].shape[1]
            raise ValueError(f"--cells-from {reference_name}: its {key} have {theirs} columns, the dataset's {mine}")
        frame = _fit(fitted[key], seed)
        axes = len(frame["sigma"])
        occupied = _occupied(ours[key], frame)
        out[key] = {"occupied": occupied, "cells": BINS**axes, "share": occupied / BINS**axes, "axes": axes,
                    "explained_variance": round(frame["explained_variance"], 4)}  # fmt: skip
    if discrete:
        out["saco"] = saco(steps)
        out["saco_definition"] = SACO
        out["oaco"] = oaco(steps)
    return out


def describe(cov: dict) -> str:
    """The coverage as one line of text: what is counted, on which grid, fitted on what."""
    s, sa = cov["states"], cov["state_actions"]
    line = (
        f"states occupy {s['occupied']} of {s['cells']} grid cells ({s['share']:.1%}), state-actions {sa['occupied']} of "
        f"{sa['cells']} ({sa['share']:.1%}); cells: {BINS} bins per axis over +-{RANGE:g} std of the top {s['axes']} principal axes "
        f"({s['explained_variance']:.0%} / {sa['explained_variance']:.0%} of the standardised variance), fitted on "
        f"{cov['fit_rows']} transitions of {cov['fitted_on']}, counted on {cov['sample_rows']} transitions"
        f"{' (a sample)' if cov['sample_rows'] < cov['transitions'] else ''}, seed {cov['seed']}"
    )
    if "saco" in cov:
        line += f"; SACo {cov['saco']:.4f} (unique (state, joint action) pairs / transitions, OG-MARL's)"
    if "oaco" in cov:
        agents = ", ".join(f"{v:.4f}" for v in cov["oaco"]["per_agent"])
        line += f"; OACo {cov['oaco']['joint']:.4f} joint, per agent {agents} (unique (observation, action) pairs / transitions)"
    return line
