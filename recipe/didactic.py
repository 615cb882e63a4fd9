"""The paper's didactic study: learned Q_tot matrices of VDN and Mix on the two-step game over
seeds, and the payoff each greedy joint policy earns (VDN settles for 7, Mix finds 8)."""

from __future__ import annotations

import numpy as np
import torch
from tqdm import tqdm

from recipe.config import RunConfig
from recipe.envs.two_step import STATE_NAMES
from recipe.packed import train_packed
from recipe.train import RunResult

# The two-step game's learned Q_tot in a results store: q_tot_<state>_<u_A><u_B> (states 0 = s1, 1 = safe, 2 = risky).
Q_TOT_COLUMNS = [f"q_tot_{s}_{a}{b}" for s in range(3) for a in (0, 1) for b in (0, 1)]


@torch.no_grad()
def q_tot_matrices(result: RunResult) -> np.ndarray:
    """[3 states, 2 (u_A), 2 (u_B)] of min-over-heads Q_tot (mean over groups for dec)."""
    agent = result.agent
    device = next(agent.parameters()).device
    states = torch.eye(3, device=device).repeat_interleave(4, 0)  # [12, 3]
    joint = torch.tensor([[a, b] for a in (0, 1) for b in (0, 1)] * 3, device=device)  # [12, 2]
    obs = states.unsqueeze(1).expand(12, 2, 3)
    actions = torch.nn.functional.one_hot(joint, 2).float()
    q = agent.critic(obs, states, actions).min(0).values.mean(-1)  # [12]
    return q.reshape(3, 2, 2).cpu().numpy()


def task_extras(result: RunResult) -> tuple[dict[str, float], str]:
    """What a run's task adds to its row (store columns) and to `recipe train`'s printout: the
    two-step game's Q_tot; nothing for other tasks. Here, where training lives, not in recipe.tasks,
    which training imports."""
    extras = EXTRAS.get(result.config.task)
    return extras(result) if extras else ({}, "")


def run_extras(result: RunResult) -> tuple[dict[str, float], str]:
    """The two-step game's learned Q_tot: store columns `q_tot_<state>_<u_A><u_B>` (states 0 = s1,
    1 = safe, 2 = risky; the didactic figure reads them) and the matrices as text."""
    if result.agent is None:
        return {}, ""
    q = q_tot_matrices(result)
    cfg = result.config
    columns = dict(zip(Q_TOT_COLUMNS, map(float, q.reshape(-1)), strict=True))
    return columns, f"Learned Q_tot ({cfg.decomposition}, {cfg.value_learning}, seed {cfg.seed}):\n{format_matrices(q)}"


def format_matrices(mean: np.ndarray, two_std: np.ndarray | None = None) -> str:
    lines = []
    for s, name in enumerate(STATE_NAMES):
        lines.append(f"  {name:<14} u_B=0            u_B=1")
        for a in (0, 1):
            cells = [f"{mean[s, a, b]:7.2f}" + (f" ± {two_std[s, a, b]:5.2f}" if two_std is not None else "") for b in (0, 1)]
            lines.append(f"    u_A={a}      " + "   ".join(cells))
    return "\n".join(lines)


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
        # member as it trains alone up to float rounding: 46 s against 92 s one after another (2-core AMD EPYC, AVX2).
        for result in train_packed(configs, progress=progress):
            if result.status != "ok":
                raise RuntimeError(f"{decomposition} seed {result.config.seed} ended {result.status}: {result.error}")
            payoffs.append(result.summary()["eval_return_mean"])
            matrices.append(q_tot_matrices(result))
        m = np.stack(matrices)
        out[decomposition] = {"payoffs": payoffs, "q_mean": m.mean(0), "q_two_std": 2 * m.std(0)}
    overall.close()
    return out


EXTRAS = {"two_step_game": run_extras}  # task -> its extras
