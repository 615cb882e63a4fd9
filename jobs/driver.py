"""The sweep driver: feeds packs of runs to a pool (serial or Ray), commits every finished run to
the store, compacts the store as the study grows, and shows progress (done / diverged / failed /
running, ETA). Grid studies and Optuna searches both run through it."""

from __future__ import annotations

import errno
import time
from collections import defaultdict

from tqdm import tqdm

from jobs.claims import Claims
from jobs.rows import Finished
from jobs.store import ResultsStore
from recipe.config import RunConfig
from sweeps.run_table import RunTable


def make_packs(configs: list[RunConfig], pack: int | str, cores: int | None = None, progress: bool = False) -> list[list[RunConfig]]:
    """Groups of up to `pack` runs that can share one computation graph (recipe.packed.pack_key);
    `pack="auto"`: as many as packing measured faster on this machine, per structure
    (recipe.autopack, with the `cores` each task gets). Runs a pack checkpoint holds pack as they
    did, whatever `pack` says now: a resume never changes a run's pack, so it resumes from that
    checkpoint (and a packed member computes what its run alone would, bit for bit)."""
    resumed, configs = _resumed_packs(configs)
    if pack != "auto" and int(pack) <= 1:
        return resumed + [[cfg] for cfg in configs]
    from recipe.packed import pack_key

    groups: dict[tuple, list[RunConfig]] = defaultdict(list)
    for cfg in configs:
        groups[pack_key(cfg)].append(cfg)
    sizes = {}
    if pack == "auto":
        from recipe.autopack import pack_size

        measured = tqdm(groups.items(), desc="pack sizes", unit="structure", disable=not progress or len(groups) < 2, leave=False)
        sizes = {key: pack_size(group, cores) for key, group in measured}
    out = resumed
    for key, group in groups.items():
        k = sizes.get(key) or int(pack)
        out += [group[i : i + k] for i in range(0, len(group), k)]
    return out


def _resumed_packs(configs: list[RunConfig]) -> tuple[list[list[RunConfig]], list[RunConfig]]:
    """The packs whose checkpoints (a complete generation, in the runs' checkpoint folders) hold
    only runs of `configs`, in their checkpoint's member order; and the other configs."""
    from pathlib import Path

    from recipe.checkpoints import checkpointed_packs

    by_id = {cfg.run_id(): cfg for cfg in configs}
    packs = []
    for folder in sorted({Path(c.checkpoint_dir) for c in configs if c.checkpoint_dir}):
        for ids in checkpointed_packs(folder):
            if all(i in by_id for i in ids):
                packs.append([by_id.pop(i) for i in ids])
    return packs, list(by_id.values())


def unbuilt_tiers(configs: list[RunConfig]) -> list[tuple[str, str, int]]:
    """The built tiers (task, quality, size) these runs read that are not in this machine's cache yet."""
    from recipe.data.meta import dataset_path, is_dataset, qualities

    wanted = {}
    for cfg in configs:
        quality = cfg.dataset.removeprefix(f"{cfg.task}/")
        if cfg.mode != "online" and quality in qualities(cfg.task):
            wanted[(cfg.task, quality, cfg.dataset_size)] = None
    return [t for t in wanted if not is_dataset(dataset_path(*t))]


def dataset_problems(runs: RunTable) -> list[str]:
    """What is wrong on this machine with the datasets these runs read, one line per dataset (with
    its runs), checked once per dataset: the study's preflight (a config is built without the disk)."""
    from collections import Counter

    from recipe.tasks import dataset_problem

    columns = zip(runs.column("task"), runs.column("dataset"), runs.column("mode"), strict=True)
    read = Counter((task, dataset) for task, dataset, mode in columns if mode != "online")
    said = {key: dataset_problem(*key) for key in read}
    return [f"{problem} ({read[key]} runs of task {key[0]})" for key, problem in said.items() if problem]


def build_tiers(configs: list[RunConfig]) -> None:
    """Build, one after another and before any run starts, the tiers these runs need: each says what
    it builds and shows its own bar, where a run's first use would build it unseen (in a worker,
    beside others building the same tier). A tier that cannot be built is left to its runs, which
    fail with the reason."""
    import sys

    from recipe.data.build import build
    from recipe.machine import cores_given
    from recipe.tasks import get_task

    tiers = unbuilt_tiers(configs)
    for i, (task, quality, size) in enumerate(tiers, 1):
        print(f"dataset {i} of {len(tiers)} this study needs and this machine lacks:", file=sys.stderr, end=" ", flush=True)
        try:
            build(task, quality, get_task(task).make_env, size=size, workers=cores_given())  # before any run: every core
        except Exception as exc:  # noqa: BLE001 - the runs on it record the full error
            print(f"could not build {task}/{quality} ({type(exc).__name__}: {exc}); its runs will fail with it", file=sys.stderr)


def make_pool(executor: str, resources, store: ResultsStore, address: str | None = None, max_concurrent: int | None = None):
    """The pool a study's packs run on: `serial` (this process) or `ray` (embedded, or the cluster at `address`)."""
    if executor == "serial":
        from jobs.serial import SerialPool

        return SerialPool(timeout_s=resources.timeout_s)
    from jobs.ray_executor import RayPool

    limits = dict(max_concurrent=max_concurrent, timeout_s=resources.timeout_s)
    return RayPool(store.running_dir, address=address, cpus=resources.cpus, gpus=resources.gpus, **limits)


class Driver:
    def __init__(self, pool, store: ResultsStore, total: int, progress: bool = True, compact_every: int = 256):
        self.pool, self.store = pool, store
        self.counts = {"ok": 0, "diverged": 0, "failed": 0, "lost": 0}
        self.compact_every, self._fresh = compact_every, 0
        self._running = 0
        self._lost_before: dict[str, int] | None = None
        self._start = time.perf_counter()
        self._bar = tqdm(total=total, disable=not progress, unit="run", dynamic_ncols=True)
        store.recover()
        self.claims = Claims(store.root).start()  # other drivers on this folder leave these runs alone

    @property
    def full(self) -> bool:
        return self.pool.in_flight >= self.pool.capacity

    def submit(self, pack: list[RunConfig]) -> None:
        # Long runs checkpoint by default (recipe.checkpoints.checkpoint_every) into the store's own folder,
        # unless the spec names one: an execution setting, so every run id stays as it is.
        folder = str(self.store.root.absolute() / ".checkpoints")
        pack = [c if c.checkpoint_dir else c.executing(checkpoint_dir=folder) for c in pack]
        self.pool.submit(pack)
        self._running += len(pack)

    def _attempts(self) -> dict[str, int]:
        """How often each stored lost run was tried before (read once, when a run is first lost)."""
        if self._lost_before is None:
            stored = self.store.statuses(extra=("attempts",))
            self._lost_before = {k: int(v.get("attempts") or 0) for k, v in stored.items() if v["status"] == "lost"}
        return self._lost_before

    def skip(self, runs: int) -> None:
        """Runs found already committed (a resumed search): counted as progress, not run."""
        self._bar.update(runs)

    def collect(self) -> list[tuple[list[RunConfig], list[Finished]]]:
        """Wait for at least one pack; commit its runs (a lost one too: with its attempts and why)."""
        done = self.pool.wait()
        for pack, runs in done:
            self._running -= len(pack)
            for run in runs:
                if run.status == "lost":
                    run.row["attempts"] = self._attempts().get(run.run_id, 0) + 1
            self.store.commit(*runs)  # a pack's runs together
            for run in runs:
                self.claims.done(run.run_id)
                self.counts[run.status] = self.counts.get(run.status, 0) + 1
            self._fresh += len(runs)
        if self._fresh >= self.compact_every:
            self.store.compact()
            self._fresh = 0
        # the counts first, then the bar moves (and redraws with them): never one run behind
        self._bar.set_postfix(
            done=self.counts["ok"], diverged=self.counts["diverged"], failed=self.counts["failed"], running=self._running, refresh=False
        )
        self._bar.update(sum(len(pack) for pack, _ in done))
        return done

    def close(self) -> dict[str, float]:
        """Stop (runs still in flight are abandoned: they stay missing), compact, and summarize."""
        self.pool.close()
        self.claims.stop()  # runs abandoned in flight: given back, a resume takes them at once
        self._bar.close()
        try:
            # even one fresh file: a run trained again (--retry-failed, a lost run) replaces its older
            # row in a part only when compacted, and until then pandas.read_parquet sees both
            self.store.compact(min_files=1)
        except OSError as exc:  # a full disk: what is committed stays as it is; the next run compacts
            if exc.errno != errno.ENOSPC:
                raise
        return {**self.counts, "seconds": round(time.perf_counter() - self._start, 2)}


class _Committed:
    """Which runs the store holds, read again whenever a `done` claim is newer than the last read:
    a done claim whose run the store has lost (a runs part damaged, cut short or deleted after its
    commit) is trained again, while one another driver has just committed is left alone."""

    def __init__(self, store: ResultsStore, claims: Claims):
        self.store, self.claims, self.read_at, self.ids = store, claims, float("-inf"), set()

    def lost(self, run_id: str) -> bool:
        since = self.claims.done_at(run_id)
        if since is None:
            return False
        if self.read_at <= since:  # read after the claim went done, so its commit is in what is read
            self.read_at, self.ids = time.time(), set(self.store.statuses())
        return run_id not in self.ids


def _take(claims: Claims, committed: _Committed, run_id: str, retry: frozenset[str]) -> bool:
    """Claim a run; where its claim says done, ask the store only then whether it still holds it."""
    return claims.take(run_id, again=run_id in retry) or (committed.lost(run_id) and claims.take(run_id, again=True))


def run_grid(
    configs: list[RunConfig], pool, store: ResultsStore, pack: int | str = 1, progress: bool = True, retry: frozenset[str] = frozenset()
) -> dict[str, float]:
    """Train `configs` (`retry`: run_ids of failed runs trained again on purpose); a run another
    driver has claimed is left to it (counted as `elsewhere`), and one whose claim says done but
    whose rows the store no longer has is trained again."""
    driver = Driver(pool, store, total=len(configs), progress=progress)
    committed = _Committed(store, driver.claims)
    elsewhere = 0
    try:
        for p in make_packs(configs, pack, getattr(pool, "cores", None), progress):
            while driver.full:
                driver.collect()
            mine = [c for c in p if _take(driver.claims, committed, c.run_id(), retry)]
            elsewhere += len(p) - len(mine)
            driver.skip(len(p) - len(mine))
            if mine:
                driver.submit(mine)
        while driver.pool.in_flight:
            driver.collect()
    finally:
        summary = driver.close()
    return {**summary, "elsewhere": elsewhere}
