"""The machine as a run sees it: its CPU (model and vector units, named beside every timing) and
how many threads a run gives torch: chosen from the size of its work and the cores the process
was given, never inherited. A small network's matmuls (2 x 64 on batches of 8 x 10) are too small
to split: a second thread only adds synchronisation, and on a machine doing anything else its
threads wait on each other (docs/speed.md has the measurements). OMP_WAIT_POLICY=PASSIVE is set in recipe/__init__.py for the same reason.

A user's OMP_NUM_THREADS wins. The choice depends only on the config and the cores given, so a
run repeated on the same machine with the same cores computes the same bits.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator

import torch

# hidden_dim x batch transitions below which one thread is fastest (docs/speed.md: where a second
# thread starts to pay, measured by network and batch size).
SMALL_WORK = 256 * 256


def cores_given() -> int:
    """The cores this process may run on (its affinity: a container's or taskset's share)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def threads_for(cfg, cores: int | None = None) -> int:
    """One thread for small work; otherwise every core given (a Ray task: its `cpus`)."""
    if os.environ.get("OMP_NUM_THREADS", "").isdigit():
        return max(1, int(os.environ["OMP_NUM_THREADS"]))
    cores = cores_given() if cores is None else max(1, int(cores))
    return 1 if cfg.hidden_dim * cfg.batch_size < SMALL_WORK else cores


@contextlib.contextmanager
def run_threads(cfg, cores: int | None = None) -> Iterator[int]:
    """torch's intra-op threads set for `cfg` while the block runs, then put back."""
    before = torch.get_num_threads()
    chosen = threads_for(cfg, cores)
    torch.set_num_threads(chosen)
    try:
        yield chosen
    finally:
        torch.set_num_threads(before)


def cpu() -> dict[str, str | int]:
    """The CPU's model and widest vector units (AVX2, AVX-512, AMX): machines of one kind differ
    tenfold in fp32 matmul speed by these alone, so every timing names them."""
    model, flags = "unknown", set()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as info:
            for line in info:
                key, _, value = line.partition(":")
                if key.strip() == "model name" and model == "unknown":
                    model = value.strip()
                elif key.strip() == "flags" and not flags:
                    flags = set(value.split())
    except OSError:
        import platform

        model = platform.processor() or platform.machine()
    units = [name for name, flag in (("AVX2", "avx2"), ("AVX-512", "avx512f"), ("AMX", "amx_tile")) if flag in flags]
    return {"cpu_model": model, "cpu_units": "/".join(units) or "none", "cores": cores_given()}


def cpu_name() -> str:
    """One line: 'AMD EPYC (AVX2), 2 cores'."""
    c = cpu()
    return f"{c['cpu_model']} ({c['cpu_units']}), {c['cores']} cores"
