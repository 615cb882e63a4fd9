"""A run alone: update from batches of the offline dataset or of the online replay buffer, in the
loop a pack's members share (recipe.loop: logging, evaluation, divergence, checkpoints), and
resume it from its checkpoint.

Modes are phases over one update counter: offline = [offline], online = [online],
offline_to_online = [offline for num_updates, then online for online_updates on purely online
rollouts with a fresh replay buffer, as the paper does it].
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import torch
from tqdm import tqdm

from recipe.agent import Agent
from recipe.batch import Batch
from recipe.checkpoints import checkpoint_every, checkpoint_path, full_disk, load_checkpoint
from recipe.config import RunConfig, phases
from recipe.data.offline import OfflineData
from recipe.data.replay import ReplayBuffer
from recipe.device import resolve_device
from recipe.evaluate import EvalEnvs
from recipe.loop import Member, Trainee, run_loop
from recipe.machine import run_threads
from recipe.online import Collector
from recipe.options import VALUE_LEARNING
from recipe.policy import save_policy
from recipe.run import RunResult, open_run, run_provenance, score_key
from recipe.tasks import Task
from recipe.tracking import open_tracker


class _Run(Trainee):
    """A run alone: a trainee of one member, offline or online (the loop is recipe.loop's)."""

    def __init__(self, cfg: RunConfig, task: Task, data: OfflineData | None, device: torch.device):
        self.cfg, self.task, self.device = cfg, task, device
        self.data = VALUE_LEARNING[cfg.value_learning].prepare(data, cfg) if data is not None else None  # n-step: its view
        self.reference = score_key(task, self.data)
        self.eval_envs = EvalEnvs(task.make_env)  # one copy per evaluation episode, kept between evaluations
        self.eval_envs.take(cfg.eval_episodes)
        with torch.random.fork_rng(devices=[device] if device.type == "cuda" else []):
            torch.manual_seed(cfg.seed)
            self.agent = self.learner = Agent(cfg, task.spec).to(device)
        if data is not None:
            self.agent.fit(data)
        self.member = Member(cfg, self.agent, torch.Generator(device=device).manual_seed(cfg.seed))
        self.members = [self.member]
        self.step = 0
        self.buffer: ReplayBuffer | None = None
        self.collector: Collector | None = None
        self.tracker = open_tracker(cfg)  # live curves (tracking=tensorboard); the rows stay the record

    def start_online(self) -> None:
        cfg = self.cfg
        online_updates = cfg.num_updates if cfg.mode == "online" else cfg.online_updates
        needed = cfg.learning_starts + online_updates * cfg.env_steps_per_update  # no bigger than the run can fill
        self.buffer = ReplayBuffer(self.task.spec, min(cfg.buffer_capacity, needed), self.device)
        self.collector = Collector(
            self.task.make_env(), self.agent.actor, self.buffer, cfg.exploration_noise, seed=cfg.seed * 100_003 + 7, device=self.device
        )

    def sample(self, phase: str, active: list[Member]) -> Batch:
        cfg, generator = self.cfg, self.member.generator
        if phase == "online":
            self.collector.collect(cfg.env_steps_per_update)
            return self.buffer.sample(cfg.batch_sequences, cfg.sequence_length, generator)
        return self.data.sample(cfg.batch_sequences, cfg.sequence_length, generator)

    def after_update(self, step: int) -> None:
        cfg = self.cfg
        if cfg.policy_dir and cfg.policy_every and step % cfg.policy_every == 0:
            save_policy(
                Path(cfg.policy_dir) / f"actor_{step:08d}.pt",
                self.agent.actor,
                self.task.spec,
                cfg.task,
                cfg.hidden_dim,
                cfg.hidden_layers,
                step,
                cfg.extraction,
            )

    def annotate(self, rows: list[dict[str, Any]], phase: str) -> None:
        if phase == "online":
            (row,) = rows
            finished, self.collector.finished = self.collector.finished, []
            row["env_steps"] = self.collector.env_steps
            if finished:
                row["train_return_mean"] = sum(finished) / len(finished)

    def can_checkpoint(self, phase: str) -> bool:
        return phase != "online" or self.collector.at_episode_start

    def checkpoint(self, phase: str) -> dict:
        payload = {
            "run_id": self.cfg.run_id(),
            "step": self.step,
            "phase": phase,
            "rows": self.member.rows,
            "agent": self.agent.state_dict(),
            "optimizer": self.agent.optimizer_state(),
            "generator": self.member.generator.get_state(),
        }
        if phase == "online":
            payload["buffer"], payload["collector"] = self.buffer.state_dict(), self.collector.state_dict()
        return payload

    def restore(self, payload: dict) -> str:
        if payload["run_id"] != self.cfg.run_id():
            raise ValueError(f"checkpoint belongs to run {payload['run_id']}, not {self.cfg.run_id()}")
        self.step, self.member.rows = int(payload["step"]), list(payload["rows"])
        self.agent.load_state_dict(payload["agent"])
        self.agent.updates = self.step
        self.agent.load_optimizer(payload["optimizer"])
        self.member.generator.set_state(payload["generator"])
        if payload["phase"] == "online":
            self.start_online()
            self.buffer.load_state_dict(payload["buffer"])
            self.collector.load_state_dict(payload["collector"])
        return payload["phase"]

    def close(self) -> None:
        if self.tracker is not None:
            self.tracker.close()
        self.eval_envs.close()
        if self.collector is not None:
            self.collector.env.close()


def train(
    cfg: RunConfig, *, data: OfflineData | None = None, progress: bool = False, stop_at: int | None = None, cores: int | None = None
) -> RunResult:
    """Run `cfg` to the end (or resume it from its checkpoint). `stop_at`: stop as `interrupted`
    at the first checkpoint written at or after that update, as a preempted job would. `cores`: the
    cores this run may use (default: the process's), of which it takes what its size gains from."""
    with run_threads(cfg, cores):
        return _train(cfg, data, progress, stop_at)


def _train(cfg: RunConfig, data: OfflineData | None, progress: bool, stop_at: int | None) -> RunResult:
    started = time.perf_counter()
    device = resolve_device(cfg.device)
    plan = phases(cfg)
    task, data = open_run(cfg, data)
    run = _Run(cfg, task, data.to(device) if data is not None else None, device)
    member = run.member
    ckpt = checkpoint_path(cfg)
    payload = load_checkpoint(ckpt, device, run_id=cfg.run_id())
    resumed_phase = run.restore(payload) if payload is not None else None
    resumed_from = run.step
    bar = tqdm(
        total=plan[-1][1],
        initial=run.step,
        disable=not progress,
        leave=False,
        unit="upd",
        desc=f"{cfg.task} {cfg.decomposition}/{cfg.value_learning}/{cfg.extraction} s{cfg.seed}",
    )
    try:
        for phase, end in plan:
            if run.step >= end:
                continue
            if phase == "online" and resumed_phase != "online":
                run.start_online()
                run.collector.collect(cfg.learning_starts, random_policy=cfg.mode == "online")
            run_loop(run, phase, end, bar, ckpt, checkpoint_every(cfg), stop_at)
            if member.status != "ok":
                break
    except Exception as exc:  # a crash in the loop is recorded as a failed run, keeping its rows
        if full_disk(exc):
            raise
        member.status, member.error = "failed", f"{type(exc).__name__}: {exc}"
    finally:
        bar.close()
        run.close()
    if member.status in ("ok", "diverged") and ckpt and ckpt.exists():
        ckpt.unlink()  # finished (divergence is a result too): the rows hold it
    return RunResult(
        config=cfg,
        status=member.status,
        rows=member.rows,
        provenance=run_provenance(task, data),
        error=member.error,
        agent=run.agent,
        wall_seconds=time.perf_counter() - started,
        resumed_from=resumed_from,
    )
