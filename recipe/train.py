"""One run: sample batches from the in-memory dataset, update, log diagnostics every `log_every`
updates (the loop's only host synchronisation), evaluate every `eval_every`, and stop a run whose
loss is not finite or whose |Q_tot| passes the divergence bound: divergence is a result."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import torch
from tqdm import tqdm

from recipe.agent import Agent
from recipe.build import resolve_device
from recipe.config import RunConfig
from recipe.data.offline import OfflineData
from recipe.evaluate import evaluate
from recipe.provenance import provenance
from recipe.tasks import get_task


@dataclass
class RunResult:
    config: RunConfig
    status: str  # ok | diverged | failed
    rows: list[dict[str, Any]]
    provenance: dict[str, str]
    error: str = ""
    agent: Agent | None = field(default=None, repr=False)

    @property
    def run_id(self) -> str:
        return self.config.run_id()

    def summary(self) -> dict[str, Any]:
        """The run in one flat dict: identity, status, final diagnostics and final evaluation."""
        last = self.rows[-1] if self.rows else {}
        evals = [r for r in self.rows if "eval_return_mean" in r]
        speeds = [r["updates_per_second"] for r in self.rows if "updates_per_second" in r]
        out: dict[str, Any] = {
            "run_id": self.run_id,
            "status": self.status,
            "steps": int(last.get("step", 0)),
            "updates_per_second": float(sum(speeds) / len(speeds)) if speeds else float("nan"),
            "eval_return_mean": evals[-1]["eval_return_mean"] if evals else None,
        }
        if self.error:
            out["error"] = self.error
        out.update({k: v for k, v in last.items() if k not in out})
        return out


def _diverged(row: dict[str, float], bound: float) -> bool:
    values = (row.get("loss", 0.0), row.get("grad_norm", 0.0), row.get("q_tot_abs_max", 0.0))
    return not all(math.isfinite(v) for v in values) or row.get("q_tot_abs_max", 0.0) > bound


def train(cfg: RunConfig, *, data: OfflineData | None = None, progress: bool = False) -> RunResult:
    device = resolve_device(cfg.device)
    task = get_task(cfg.task)
    data = (data if data is not None else task.load_dataset(cfg.dataset)).to(device)
    env = task.make_env() if task.make_env else None
    with torch.random.fork_rng(devices=[device] if device.type == "cuda" else []):
        torch.manual_seed(cfg.seed)
        agent = Agent(cfg, task.spec).to(device)
    generator = torch.Generator(device=device).manual_seed(cfg.seed)
    rows: list[dict[str, Any]] = []
    status, error = "ok", ""
    bar = tqdm(total=cfg.num_updates, desc=f"{cfg.task} {cfg.decomposition}/{cfg.value_learning}/{cfg.extraction} s{cfg.seed}", disable=not progress, leave=False, unit="upd")
    window_start, window_steps = time.perf_counter(), 0
    try:
        for step in range(1, cfg.num_updates + 1):
            metrics = agent.update(data.sample(cfg.batch_sequences, cfg.sequence_length, generator))
            window_steps += 1
            last = step == cfg.num_updates
            log, do_eval = step % cfg.log_every == 0 or last, env is not None and (step % cfg.eval_every == 0 or last)
            if not (log or do_eval):
                continue
            names = list(metrics)
            values = torch.stack([metrics[k].float() for k in names]).tolist()  # one host sync
            now = time.perf_counter()
            row: dict[str, Any] = {"step": step, **dict(zip(names, values, strict=True)), "updates_per_second": window_steps / (now - window_start)}
            if _diverged(row, cfg.divergence_bound):
                rows.append(row)
                status = "diverged"
                break
            if do_eval:
                row.update(evaluate(env, agent.actor, cfg.eval_episodes, seed=cfg.seed * 100_003, device=device))
            rows.append(row)
            bar.update(window_steps)
            bar.set_postfix({"q": f"{row['q_tot_mean']:.3g}", "td": f"{row['td_loss_raw']:.3g}", **({"ret": f"{row['eval_return_mean']:.3g}"} if do_eval else {})})
            window_start, window_steps = time.perf_counter(), 0
    except Exception as exc:  # a crash in the loop is recorded as a failed run, keeping its rows
        status, error = "failed", f"{type(exc).__name__}: {exc}"
    finally:
        bar.close()
        if env is not None:
            env.close()
    return RunResult(config=cfg, status=status, rows=rows, provenance=provenance(data.checksum), error=error, agent=agent)
