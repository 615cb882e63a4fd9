"""Running packs of runs on Ray core tasks (not Ray Tune): an embedded local Ray by default, or an
existing cluster with `address` / RAY_ADDRESS. One task per pack, with the spec's resources; the
task calls the same `execute` as the serial pool and returns the rows, which the driver commits
(so the results folder lives with the driver: workers on other nodes need no shared filesystem).

Failures: a worker that dies (killed, out of memory, preempted) is a system failure and Ray
retries the task up to `retries` times; an exception inside a run (a bad config, a missing
dataset) is caught by `execute` and comes back as a failed run with its traceback, never retried;
divergence is a result. A driver killed at any moment loses only the runs in flight.
"""

from __future__ import annotations

import atexit
import contextlib
import os
import sys
import time
from pathlib import Path

from jobs.rows import Finished, lost, timed_out
from jobs.serial import warm
from recipe.config import RunConfig


def _task(configs: list[dict], cpus: float, running_dir: str) -> list[Finished]:
    """Runs inside a Ray worker: at most one thread per CPU it was given (oversubscribed OpenMP
    threads slow small models down by an order of magnitude), one for small networks (recipe.machine)."""
    from jobs.serial import execute

    pack = [RunConfig(**c) for c in configs]
    # Which process runs what, for the worker-kill test and a curious user; best effort, since
    # on another node the driver's folder may not exist.
    markers = [Path(running_dir) / cfg.run_id() for cfg in pack]
    try:
        for marker in markers:
            marker.parent.mkdir(parents=True, exist_ok=True)
            marker.write_text(str(os.getpid()))
    except OSError:
        markers = []
    try:
        return execute(pack, cores=max(1, int(cpus)))
    finally:
        for marker in markers:
            marker.unlink(missing_ok=True)


# The address space an embedded Ray needs (AMD EPYC, Ray 2.61): under `ulimit -v` of 3-6 GiB its node timed
# out, at 8 it hung, at 16 it ran; under 3 its own threads failed to start and it aborted the process.
RAY_ADDRESS_SPACE = 16 << 30


def _address_space_limit() -> int | None:
    """This process's address-space limit (bytes), where it is below what an embedded Ray needs."""
    import resource

    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    return soft if soft != resource.RLIM_INFINITY and soft < RAY_ADDRESS_SPACE else None


@contextlib.contextmanager
def _stderr_to(path: Path):
    """Ray's core writes its own lines ("Generated new authentication token ...") straight to file
    descriptor 2 while it starts; they go to `path`, and come back to the terminal only if it fails."""
    path.parent.mkdir(parents=True, exist_ok=True)
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(path, "ab") as log:
            os.dup2(log.fileno(), 2)
            try:
                yield
            except BaseException:
                os.dup2(saved, 2)
                with contextlib.suppress(Exception), open(path, "rb") as said:  # under a memory limit even this can fail
                    said.seek(max(0, path.stat().st_size - 4000))
                    sys.stderr.write(said.read().decode(errors="replace"))
                raise
    finally:
        os.dup2(saved, 2)
        os.close(saved)


class Infeasible(ValueError):
    """A run asks for more than any Ray node has: Ray would wait for it forever, without a word."""


def _check_feasible(ray, cpus: float, gpus: float) -> None:
    nodes = [n["Resources"] for n in ray.nodes() if n.get("Alive")]
    most = {k: max((r.get(k, 0.0) for r in nodes), default=0.0) for k in ("CPU", "GPU")}
    if cpus > most["CPU"] or gpus > most["GPU"]:
        ray.shutdown()
        raise Infeasible(
            f"resources: a run asks for {cpus:g} CPUs and {gpus:g} GPUs, but the largest Ray node has {most['CPU']:g} CPUs "
            f"and {most['GPU']:g} GPUs, so no run would ever start; lower `resources` in the spec"
        )


def _check_reachable(address: str, timeout_s: float = 5.0) -> None:
    """An address naming a host and port (`H:P`, `ray://H:P`) must answer a TCP connection within
    `timeout_s`: ray.init would otherwise retry for minutes, saying nothing. `local` and `auto` pass."""
    import socket

    host, _, port = address.removeprefix("ray://").rpartition(":")
    if not host or not port.isdigit():
        return
    try:
        socket.create_connection((host, int(port)), timeout=timeout_s).close()
    except OSError as exc:
        raise Infeasible(f"--address {address}: nothing answers there ({exc.strerror or exc}); is the cluster's head running?") from None


class RayPool:
    def __init__(
        self,
        running_dir: Path,
        *,
        address: str | None = None,
        cpus: float = 1.0,
        gpus: float = 0.0,
        max_concurrent: int | None = None,
        retries: int = 2,
        timeout_s: float | None = None,
    ) -> None:
        import ray

        self._ray = ray
        # No address: a new embedded Ray ("local"; None would join, or hang on, whatever `ray
        # start` last left on this machine). Embedded means no dashboard (one started would
        # listen on 127.0.0.1 only, Ray's default); on a cluster the head's own settings apply.
        address = address or os.environ.get("RAY_ADDRESS") or "local"
        if address == "local":  # Ray starts its workers at nice 15: beside any other job they got 3-4% of a core
            os.environ.setdefault("RAY_worker_niceness", "0")
        _check_reachable(address)
        if address == "local" and not ray.is_initialized() and (limit := _address_space_limit()) is not None:
            raise Infeasible(
                f"embedded Ray did not start (this process's address space is limited to {limit / 2**30:.1f} GiB, `ulimit -v`; "
                f"Ray's node needs about {RAY_ADDRESS_SPACE >> 30}: below that it hangs or aborts); run with --executor serial"
            )
        if not ray.is_initialized():
            with _stderr_to(Path(running_dir).parent / ".ray.log"):
                try:
                    ray.init(address=address, include_dashboard=False, log_to_driver=False, configure_logging=False)
                except ConnectionError as exc:  # Ray gave up on the address (after its own retries)
                    raise Infeasible(f"--address {address}: {exc}; is the cluster's head running?") from None
                except Exception as exc:  # noqa: BLE001 - Ray's own start failed (its raylet under a memory limit, say)
                    if address != "local":
                        raise
                    log = Path(running_dir).parent / ".ray.log"
                    with contextlib.suppress(Exception):  # what it started, stopped now: at exit, under a memory limit, a traceback
                        ray.shutdown()
                    atexit.unregister(ray.shutdown)
                    said = (str(exc).strip().splitlines() or [type(exc).__name__])[0]  # a MemoryError says nothing
                    raise Infeasible(
                        f"embedded Ray did not start ({said}; its log: {log}); under a memory or process limit, run with --executor serial"
                    ) from None
        _check_feasible(ray, cpus, gpus)
        self._remote = ray.remote(num_cpus=cpus, num_gpus=gpus, max_retries=retries, retry_exceptions=False)(_task)
        self.capacity = max_concurrent or max(1, int(ray.cluster_resources().get("CPU", 1) // cpus))
        self._cpus, self._running_dir, self._retries = cpus, str(running_dir), retries
        self.cores = max(1, int(cpus))  # what a task's threads may use (recipe.machine)
        self._timeout_s = timeout_s
        self._refs: dict = {}
        self._started: dict = {}  # ref -> when it was submitted
        # Each worker's imports while the driver still packs the runs (a first run paid them in its own time)
        warming = ray.remote(num_cpus=cpus, max_retries=0)(warm)
        for _ in range(self.capacity):
            warming.remote()  # runs whether or not its result is ever asked for

    @property
    def in_flight(self) -> int:
        return len(self._refs)

    def submit(self, pack: list[RunConfig]) -> None:
        ref = self._remote.remote([c.model_dump() for c in pack], self._cpus, self._running_dir)
        self._refs[ref], self._started[ref] = pack, time.monotonic()

    def wait(self) -> list[tuple[list[RunConfig], list[Finished]]]:
        """The packs that finished (at least one); a pack whose retries ran out comes back as lost
        runs, with Ray's reason; one past the timeout, as timed-out runs."""
        while True:
            expired = self._expired()
            if expired:
                return expired
            timeout = None if self._timeout_s is None else max(0.1, min(self._started.values()) + self._timeout_s - time.monotonic())
            done, _ = self._ray.wait(list(self._refs), num_returns=1, timeout=timeout)
            if done:
                break
        out = []
        for ref in done:
            pack = self._refs.pop(ref)
            self._started.pop(ref, None)
            try:
                out.append((pack, self._ray.get(ref)))
            except self._ray.exceptions.RayError as exc:
                reason = f"worker lost after {1 + self._retries} attempts: {type(exc).__name__}: {str(exc).strip().splitlines()[0][:300]}"
                out.append((pack, [lost(cfg, reason) for cfg in pack]))
        return out

    def _expired(self) -> list[tuple[list[RunConfig], list[Finished]]]:
        """Packs past the timeout: their workers are killed and their runs stored as timed out."""
        if self._timeout_s is None:
            return []
        now, out = time.monotonic(), []
        for ref in [r for r, t in self._started.items() if now - t > self._timeout_s]:
            self._ray.cancel(ref, force=True)
            pack = self._refs.pop(ref)
            self._started.pop(ref)
            out.append((pack, [timed_out(cfg, self._timeout_s) for cfg in pack]))
        return out

    def close(self) -> None:
        """Drop what is in flight. Shutting Ray down ends the driver's tasks (an embedded Ray's workers
        with it); cancelling each one first made Ray 2.61 abort now and then on a late reply
        ("Tried to complete task that was not pending")."""
        if self._refs:
            self._ray.shutdown()
        self._refs.clear()
        self._started.clear()
