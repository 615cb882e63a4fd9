"""Running a study on Ray core tasks (not Ray Tune): an embedded local Ray by default, or an
existing cluster with `address` / RAY_ADDRESS. One task per run, with the spec's resources; the
task calls the same `execute` as the serial executor, so a run commits itself to the store.

Failures: a worker that dies (killed, out of memory, preempted) is a system failure and Ray
retries the task up to `retries` times; an exception inside a run (a bad config, a missing
dataset) is caught by `execute` and stored as a failed run with its traceback, never retried;
divergence is a result. A driver killed at any moment loses only the runs in flight: rerunning
the same command skips every committed run, and a run committed twice (a straggler of the dead
driver) lands on the same file name, so each run is in the store exactly once.
"""

from __future__ import annotations

import os
import time

from tqdm import tqdm

from jobs.store import ResultsStore
from recipe.config import RunConfig


def _task(config: dict, store_root: str, cpus: float) -> str:
    """Runs inside a Ray worker: one thread per CPU it was given (oversubscribed OpenMP threads
    slow small models down by an order of magnitude)."""
    import torch

    from jobs.serial import execute

    torch.set_num_threads(max(1, int(cpus)))
    cfg, store = RunConfig(**config), ResultsStore(store_root)
    marker = store.running_dir / cfg.run_id()  # which process runs what: for `sweep status` and the worker-kill test
    marker.parent.mkdir(parents=True, exist_ok=True)
    marker.write_text(str(os.getpid()))
    try:
        return execute(cfg, store)
    finally:
        marker.unlink(missing_ok=True)


def run_ray(
    configs: list[RunConfig],
    store: ResultsStore,
    *,
    address: str | None = None,
    cpus: float = 1.0,
    gpus: float = 0.0,
    max_concurrent: int | None = None,
    retries: int = 2,
    progress: bool = True,
) -> dict[str, int]:
    import ray

    address = address or os.environ.get("RAY_ADDRESS")
    if not ray.is_initialized():
        # Embedded: no dashboard; on a cluster the head's own settings apply.
        ray.init(address=address, include_dashboard=False, log_to_driver=False, configure_logging=False)
    remote = ray.remote(num_cpus=cpus, num_gpus=gpus, max_retries=retries, retry_exceptions=False)(_task)
    limit = max_concurrent or max(1, int(ray.cluster_resources().get("CPU", 1) // cpus))
    pending = list(configs)
    in_flight: dict = {}
    counts = {"ok": 0, "diverged": 0, "failed": 0}
    start = time.perf_counter()
    with tqdm(total=len(configs), disable=not progress, unit="run") as bar:
        while pending or in_flight:
            while pending and len(in_flight) < limit:
                cfg = pending.pop(0)
                in_flight[remote.remote(cfg.model_dump(), str(store.root), cpus)] = cfg
            done, _ = ray.wait(list(in_flight), num_returns=1)
            for ref in done:
                in_flight.pop(ref)
                try:
                    status = ray.get(ref)
                except ray.exceptions.RayError:  # retries exhausted: the run stays missing for the next call
                    status = "lost"
                counts[status] = counts.get(status, 0) + 1
                bar.update(1)
            bar.set_postfix(done=counts["ok"], diverged=counts["diverged"], failed=counts["failed"], running=len(in_flight))
    counts["seconds"] = round(time.perf_counter() - start, 2)
    return counts
