"""The paper's didactic study: learned Q_tot matrices of VDN and Mix on the two-step game over
seeds, and the payoff each greedy joint policy earns (VDN settles for 7, Mix finds 8)."""

from __future__ import annotations

import numpy as np
from tqdm import tqdm

from recipe.config import RunConfig
from recipe.envs.two_step import q_tot_matrices
from recipe.packed import train_packed


def run_didactic(seeds: int = 5, value_learning: str = "td", progress: bool = True, **overrides) -> dict[str, dict]:
    """Train VDN and Mix over `seeds` seeds; return per decomposition the greedy payoffs and matrices."""
    out = {}
    order = ("vdn", "mix")
    overall = tqdm(order, desc="didactic: VDN, then Mix", unit="decomposition", disable=not progress)
    for decomposition in overall:
        overall.set_postfix_str(f"{decomposition}: {seeds} seeds in one pack")
        payoffs, matrices = [], []
        configs = [
            RunConfig(task="two_step_game", decomposition=decomposition, value_learning=value_learning, seed=seed, **overrides)
            for seed in range(seeds)
        ]
        # The seeds differ only in seed: one packed task trains them together (recipe.packed), each
        # member bit for bit as it trains alone, in about half the time of one after another (docs/speed.md).
        for result in train_packed(configs, progress=progress):
            if result.status != "ok":
                raise RuntimeError(f"{decomposition} seed {result.config.seed} ended {result.status}: {result.error}")
            payoffs.append(result.summary()["eval_return_mean"])
            matrices.append(q_tot_matrices(result))
        m = np.stack(matrices)
        out[decomposition] = {"payoffs": payoffs, "q_mean": m.mean(0), "q_two_std": 2 * m.std(0)}
    overall.close()
    return out
