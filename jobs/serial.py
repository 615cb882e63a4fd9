"""What every executor runs: `execute` trains a pack of runs (one run, or K that share a graph) and
returns their rows; the driver commits them. The serial pool runs packs one after another in this
process through the very same function a Ray worker calls, for debugging and tests."""

from __future__ import annotations

import time
import traceback
from collections import deque

from jobs.rows import Finished, finished
from recipe.checkpoints import full_disk
from recipe.config import RunConfig
from recipe.run import RunResult
from recipe.train import train


def _failed(cfg: RunConfig, pack_size: int = 1) -> RunResult:
    return RunResult(config=cfg, status="failed", rows=[], provenance={"code_version": "", "dataset_checksum": ""}, pack_size=pack_size)


USER_ERRORS = (ValueError, FileNotFoundError, ImportError)  # a missing or mismatched dataset: said in one line


def _error(exc: BaseException) -> str:
    """A user's error in one line (it names the field, file or value); anything else, its traceback."""
    return f"{type(exc).__name__}: {exc}" if isinstance(exc, USER_ERRORS) else traceback.format_exc()


def warm() -> None:
    """What a worker process imports before its first run (a task per Ray worker, sent as the pool
    starts, while the driver still packs the runs): the trainers, every option's behaviour, and
    torch's optimizer, which pulls torch._dynamo in on first use. Otherwise each worker's first run
    pays them in its own time."""
    import torch

    import recipe.packed  # noqa: F401 - the import is the warm-up
    from recipe.options import ALL

    for registry in ALL.values():
        for name in registry.names():
            registry[name]  # imports its behaviour's module
    torch.optim.Adam([torch.zeros(1, requires_grad=True)], fused=True)


def execute(configs: list[RunConfig], cores: int | None = None) -> list[Finished]:
    """Train the pack on at most `cores` cores (default: this process's); a crash is a failed run
    with its error (setup errors such as a missing dataset are results of the study too, and are
    never retried)."""
    start = time.perf_counter()
    if len(configs) > 1:  # the seam for packed training (one task, K runs sharing one graph)
        from recipe.packed import train_packed

        try:
            results, error = train_packed(configs, cores=cores), ""
        except Exception as exc:
            if full_disk(exc):
                raise
            results, error = [_failed(cfg, len(configs)) for cfg in configs], _error(exc)
        share = (time.perf_counter() - start) / len(configs)  # each run's share of the pack's wall time
        return [finished(result, share, error) for result in results]
    (cfg,) = configs
    try:
        result, error = train(cfg, cores=cores), ""
    except Exception as exc:
        if full_disk(exc):  # the driver stops the study cleanly; the run stays missing and resumes
            raise
        result, error = _failed(cfg), _error(exc)
    return [finished(result, time.perf_counter() - start, error)]


class RunTimeout(Exception):
    """Raised in the training thread when a run passes resources.timeout_s (serial pool)."""


class SerialPool:
    """One pack at a time, here: `wait` trains the oldest submitted pack. With `timeout_s`, a pack
    past it is interrupted by SIGALRM and stored as failed (timeout); a hang inside C code that
    never returns to Python cannot be interrupted here: the Ray pool kills such a worker."""

    capacity = 1
    cores = None  # a pack here uses this process's cores

    def __init__(self, timeout_s: float | None = None) -> None:
        self._queue: deque[list[RunConfig]] = deque()
        self.timeout_s = timeout_s

    @property
    def in_flight(self) -> int:
        return len(self._queue)

    def submit(self, pack: list[RunConfig]) -> None:
        self._queue.append(pack)

    def wait(self) -> list[tuple[list[RunConfig], list[Finished] | None]]:
        pack = self._queue.popleft()
        if self.timeout_s is None:
            return [(pack, execute(pack))]
        import signal

        def expire(signum, frame):
            raise RunTimeout(f"stopped after resources.timeout_s = {self.timeout_s:g} s")

        previous = signal.signal(signal.SIGALRM, expire)
        signal.setitimer(signal.ITIMER_REAL, self.timeout_s)
        try:
            runs = execute(pack)
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, previous)
        for run in runs:  # the run's own error handling caught it: say it plainly
            if "RunTimeout" in str(run.row.get("error", "")):
                run.row["status"], run.row["error"] = "failed", f"timeout: stopped after resources.timeout_s = {self.timeout_s:g} s"
        return [(pack, runs)]

    def close(self) -> None:
        self._queue.clear()
