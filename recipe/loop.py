"""The training loop, one for a run alone (recipe.train) and for a pack of runs (recipe.packed).

A `Trainee` is what the loop drives: its members (one per run; a run alone is a trainee of one),
the learner that updates them all at once (an Agent, or a PackedAgent over stacked parameters),
where batches come from, and how its state is checkpointed. The loop owns the schedule: update,
log diagnostics every `log_every` updates (its only host synchronisation), evaluate every
`eval_every`, stop a member whose loss is not finite or whose |Q_tot| passes the divergence bound
(divergence is a result), and checkpoint every `checkpoint_every` updates.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
from tqdm import tqdm

from recipe.agent import Agent, Metrics, Updates
from recipe.batch import Batch
from recipe.checkpoints import save_checkpoint
from recipe.config import RunConfig
from recipe.evaluate import EvalEnvs, evaluate_many


@dataclass
class Member:
    """One run in a loop: its config, agent, sampling stream, rows and outcome."""

    cfg: RunConfig
    agent: Agent
    generator: torch.Generator
    rows: list[dict[str, Any]] = field(default_factory=list)
    status: str = "ok"  # ok | diverged | failed | interrupted
    error: str = ""
    tracker: Any = None  # a pack member's live curves (recipe.tracking), its own run's; a run alone's is the trainee's


class Trainee:
    """What the loop needs from a run alone or a pack; the subclasses fill in where they differ."""

    members: list[Member]
    learner: Updates
    eval_envs: EvalEnvs
    reference: str | None  # the score reference evaluations normalise by
    device: torch.device
    step: int = 0
    tracker = None  # a run alone's live curves (tracking=tensorboard); a pack's members each have their own

    def active(self) -> list[Member]:
        """The members still training, in the learner's order."""
        return [m for m in self.members if m.status == "ok"]

    def sample(self, phase: str, active: list[Member]) -> Batch:
        raise NotImplementedError

    def drop(self, going: list[int]) -> None:
        """Only active[i] for i in `going` train on (the others diverged)."""

    def after_update(self, step: int) -> None:
        """Work due after an update (a run alone's policy snapshots)."""

    def annotate(self, rows: list[dict[str, Any]], phase: str) -> None:
        """Entries of the logged rows that come from the trainee, not the update (online returns)."""

    def can_checkpoint(self, phase: str) -> bool:
        return True

    def checkpoint(self, phase: str) -> dict:
        raise NotImplementedError

    def save(self, path: Path, phase: str) -> None:
        save_checkpoint(path, self.checkpoint(phase))


def run_loop(trainee: Trainee, phase: str, end: int, bar: tqdm, ckpt: Path | None, every: int, stop_at: int | None) -> None:
    """Update `trainee` until update `end` of this phase or until no member trains on. `stop_at`:
    stop the members still training as `interrupted` at the first checkpoint at or after it."""
    cfg = trainee.members[0].cfg  # members share the schedule (pack_key)
    active = trainee.active()
    checkpoint_due = False
    window_start, window_steps = time.perf_counter(), 0
    while trainee.step < end and active:
        batch = trainee.sample(phase, active)
        metrics = trainee.learner.update(batch)
        trainee.step += 1
        window_steps += 1
        step, last = trainee.step, trainee.step == end
        log, do_eval = due(cfg, step, end)
        trainee.after_update(step)
        if ckpt and step % every == 0:
            checkpoint_due = True
        if log or do_eval:
            active = _close(trainee, active, metrics, step, phase, do_eval, window_steps / (time.perf_counter() - window_start))
            bar.update(window_steps)
            bar.set_postfix(_postfix((active or trainee.members)[0].rows[-1]))
            window_start, window_steps = time.perf_counter(), 0
        # Online state is reproducible only between episodes (the environment cannot be saved).
        if checkpoint_due and not last and active and trainee.can_checkpoint(phase):
            trainee.save(ckpt, phase)
            checkpoint_due = False
            if stop_at is not None and step >= stop_at:
                for m in active:
                    m.status = "interrupted"
                return


def _close(trainee: Trainee, active: list[Member], metrics: Metrics, step: int, phase: str, do_eval: bool, speed: float) -> list[Member]:
    """Log the update's rows, evaluate the members due, and return those that train on."""
    rows = metric_rows(metrics, step, phase, speed)
    trainee.annotate(rows, phase)
    for m, row in zip(active, rows, strict=True):
        m.rows.append(row)
    # the members due evaluate together (one that diverged is not evaluated)
    configs, actors = [m.cfg for m in active], [m.agent.actor for m in active]
    stopped = close_rows(rows, configs, do_eval, trainee.eval_envs, actors, trainee.reference, trainee.device)
    for m, row in zip(active, rows, strict=True):  # each member's row, the one it keeps, to its own curves
        tracker = m.tracker if m.tracker is not None else trainee.tracker
        if tracker is not None:
            tracker.log(row)
    for m, d in zip(active, stopped, strict=True):
        if d:
            m.status = "diverged"
    going = [i for i, d in enumerate(stopped) if not d]
    if going and len(going) < len(active):
        trainee.drop(going)
    return [active[i] for i in going]


def _postfix(row: dict[str, Any]) -> dict[str, str]:
    shown = {"q": row.get("q_tot_mean"), "td": row.get("td_loss_raw"), "ret": row.get("eval_return_mean")}
    return {k: f"{v:.4g}" for k, v in shown.items() if v is not None}


def due(cfg: RunConfig, step: int, end: int) -> tuple[bool, bool]:
    """(a diagnostics row, an evaluation) due after update `step` of a phase ending at `end`."""
    last = step == end
    return step % cfg.log_every == 0 or last, step % cfg.eval_every == 0 or last


def metric_rows(metrics: Metrics, step: int, phase: str, speed: float) -> list[dict[str, Any]]:
    """The update's metrics as rows, in one host synchronisation: one row for a run alone
    (metrics []), one per member for a packed run (metrics [K])."""
    names = list(metrics)
    values = torch.stack([metrics[k].float() for k in names], dim=-1).reshape(-1, len(names)).tolist()
    return [{"step": step, "phase": phase, **dict(zip(names, v, strict=True)), "updates_per_second": speed} for v in values]


def diverged(row: dict[str, Any], bound: float) -> bool:
    values = (row.get("loss", 0.0), row.get("grad_norm", 0.0), row.get("q_tot_abs_max", 0.0))
    return not all(math.isfinite(v) for v in values) or row.get("q_tot_abs_max", 0.0) > bound


def evaluate_runs(
    envs: EvalEnvs, actors: list, configs: list[RunConfig], reference: str | None, device: torch.device
) -> list[dict[str, float]]:
    """One evaluation of runs of one task (a run alone, or a pack's members), all their episodes
    stepping together, each with its share of the wall time (`eval_seconds`; the summary adds them up)."""
    started = time.perf_counter()
    seeds = [cfg.seed * 100_003 for cfg in configs]
    outs = evaluate_many(envs, actors, configs[0].eval_episodes, seeds, device, task=reference)  # a pack shares eval_episodes
    share = (time.perf_counter() - started) / len(configs)
    return [{**out, "eval_seconds": share} for out in outs]


def close_rows(
    rows: list[dict[str, Any]], configs: list[RunConfig], evaluate_now: bool, envs: EvalEnvs, actors: list, reference, device
) -> list[bool]:
    """Which runs diverged at these rows (they are not evaluated then); the others are evaluated
    together when due (rows[k], configs[k] and actors[k] are run k's)."""
    stopped = [diverged(row, cfg.divergence_bound) for row, cfg in zip(rows, configs, strict=True)]
    going = [k for k, d in enumerate(stopped) if not d]
    if evaluate_now and going:
        outs = evaluate_runs(envs, [actors[k] for k in going], [configs[k] for k in going], reference, device)
        for k, out in zip(going, outs, strict=True):
            rows[k].update(out)
    return stopped
