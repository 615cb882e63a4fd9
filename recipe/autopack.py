"""`pack: auto`: how many runs of one structure to train as one packed task, measured on the
machine at hand rather than assumed. Packing K small runs shares out each update's fixed cost
(Python, dispatch, small kernels); on a CPU, wide networks gain nothing from it (their matmuls
already fill the cores) and lose cache. Which side a structure falls on depends on the CPU, so it
is timed: the structure's own update alone, and K of them packed, on random batches of the task's
shapes, with the threads its runs will get, compiled where the runs are (`compile: true`), with the
seconds compiling takes. A few seconds per structure (under compile, its compiling), then cached
on disk per CPU, torch version, threads and structure (`<cache>/speed/pack.json`). The choice
weighs the group's whole length: compiling, then every update.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import torch

from recipe.agent import Agent
from recipe.config import STRUCTURE_FIELDS, RunConfig
from recipe.machine import cpu, run_threads, threads_for
from recipe.options import VALUE_LEARNING

MAX_PACK = 16  # past 16 members the aggregate rate of 2 x 64 runs stopped growing (recipe bench --study)
GAIN = 1.15  # packing must beat runs one after another by this much to be chosen (timing noise)
SLOW_UPDATE_S = 0.1  # an update this slow has no fixed cost worth sharing: not measured packed
# What sets an update's shape, and so whether packing pays, is measured once per combination of the
# fields flagged `structure` (recipe.config.STRUCTURE_FIELDS): a grid's value learning and extraction
# change a few small terms of the loss, not the networks' sizes (design_space_v2's 72 cells are 12
# measurements).


def _cache_file() -> Path:
    from recipe.data.meta import cache_dir

    return cache_dir().parent / "speed" / "pack.json"


def _key(cfg: RunConfig, spec, members: int, threads: int) -> str:
    c = cpu()
    parts = {
        "measured": 2,  # 2: compiled where the runs are, with compile seconds (1 timed every structure eager)
        "cpu": c["cpu_model"],
        "units": c["cpu_units"],
        "torch": torch.__version__,
        "threads": threads,
        "members": members,
        "shape": [spec.n_agents, spec.obs_dim, spec.state_dim, spec.action_dim, spec.discrete],
        **{f: getattr(cfg, f) for f in STRUCTURE_FIELDS},
    }
    return json.dumps(parts, sort_keys=True)


def _rate(update, seconds: float, device: torch.device) -> tuple[float, float]:
    """(updates per second, seconds of one update) over at least `seconds`, after two warm-up updates
    (on a GPU, waiting for the device: its kernels run after the call returns)."""
    from recipe.device import synchronize

    update()
    update()
    synchronize(device)
    start, n = time.perf_counter(), 0
    while n < 3 or time.perf_counter() - start < seconds:
        update()
        n += 1
        synchronize(device)
    per = (time.perf_counter() - start) / n
    return 1.0 / per, per


def measure(cfg: RunConfig, spec, members: int, seconds: float = 0.4) -> dict:
    """Aggregate updates/s of one run alone and of `members` packed (random batches of the spec's
    shapes), and under `compile: true` the seconds each one's compiling took (`*_compile_s`): once
    per structure and process, which short runs feel and long ones do not (`pack_size`)."""
    from recipe.data.offline import random_data
    from recipe.device import resolve_device
    from recipe.packed import PackedAgent, sample_members

    device = resolve_device(cfg.device)
    data = VALUE_LEARNING[cfg.value_learning].prepare(random_data(spec, 5_000).to(device), cfg)  # as the run's (n-step: its view)
    torch.manual_seed(0)
    agent = Agent(cfg, spec).to(device)
    gen = torch.Generator(device=device).manual_seed(0)
    solo_update = lambda: agent.update(data.sample(cfg.batch_sequences, cfg.sequence_length, gen))  # noqa: E731
    out = {"solo": None, "packed": None, "solo_compile_s": _first(solo_update, device) if cfg.compile else 0.0}
    out["solo"], per_update = _rate(solo_update, seconds, device)
    if members > 1 and per_update < SLOW_UPDATE_S:
        agents = [Agent(cfg.model_copy(update={"seed": s}), spec).to(device) for s in range(members)]
        packed = PackedAgent(agents)
        gens = [torch.Generator(device=device).manual_seed(s) for s in range(members)]
        pack_update = lambda: packed.update(sample_members(data, gens, cfg.batch_sequences, cfg.sequence_length))  # noqa: E731
        out["packed_compile_s"] = _first(pack_update, device) if cfg.compile else 0.0
        rate, _ = _rate(pack_update, seconds, device)
        out["packed"] = members * rate
    return out


def _first(update, device: torch.device) -> float:
    """Seconds of a first update: under compile, its compiling."""
    from recipe.device import synchronize

    start = time.perf_counter()
    update()
    synchronize(device)
    return time.perf_counter() - start


def pack_size(group: list[RunConfig], cores: int | None = None) -> int:
    """Members per pack for runs that can share one graph (equal pack_key): all of them (at most
    MAX_PACK) if packing them measured GAIN times faster than one after another here, else 1."""
    from recipe.packed import pack_key
    from recipe.tasks import get_task

    cfg = group[0]
    if len(group) < 2 or pack_key(cfg)[0] == "alone":
        return 1
    members = min(len(group), MAX_PACK)
    spec = get_task(cfg.task).resolve(cfg.layout, cfg.dataset if cfg.mode != "online" else "").spec
    threads = threads_for(cfg, cores)
    key = _key(cfg, spec, members, threads)
    file = _cache_file()
    try:
        cache = json.loads(file.read_text())
    except (OSError, json.JSONDecodeError):
        cache = {}
    if key not in cache:
        with run_threads(cfg, cores):
            cache[key] = measure(cfg, spec, members)
        try:
            file.parent.mkdir(parents=True, exist_ok=True)
            tmp = file.with_suffix(f".{os.getpid()}.tmp")
            tmp.write_text(json.dumps(cache, indent=1))
            os.replace(tmp, file)
        except OSError:  # a read-only cache: measured again next time
            pass
    got = cache[key]
    if got["packed"] is None:
        return 1
    # Seconds for the group's updates, compiling included: a pack compiles its own graph once,
    # runs alone share one graph (a second agent of a structure reuses the first's in a process).
    work = members * cfg.num_updates
    alone = got.get("solo_compile_s", 0.0) + work / got["solo"]
    packed = got.get("packed_compile_s", 0.0) + work / got["packed"]
    return members if alone >= GAIN * packed else 1
