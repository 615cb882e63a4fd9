"""The serial executor: every missing run of a study, one after another, in this process, through
the same run-and-commit function that a Ray worker calls (`execute`)."""

from __future__ import annotations

import time
import traceback
from collections.abc import Iterable

from tqdm import tqdm

from jobs.store import ResultsStore
from recipe.config import RunConfig
from recipe.train import RunResult, train


def execute(cfg: RunConfig, store: ResultsStore) -> str:
    """Train one run and commit it to the store; a crash is stored as a failed run with its traceback."""
    start = time.perf_counter()
    try:
        result = train(cfg)
        error = result.error
    except Exception:  # setup errors (a missing dataset, a bad environment) are results of the study too
        result = RunResult(config=cfg, status="failed", rows=[], provenance={"code_version": "", "dataset_checksum": ""})
        error = traceback.format_exc()
    store.write(result, time.perf_counter() - start, error)
    return result.status


def run_serial(configs: Iterable[RunConfig], store: ResultsStore, progress: bool = True) -> dict[str, int]:
    configs = list(configs)
    counts = {"ok": 0, "diverged": 0, "failed": 0}
    with tqdm(total=len(configs), disable=not progress, unit="run") as bar:
        for cfg in configs:
            status = execute(cfg, store)
            counts[status] = counts.get(status, 0) + 1
            bar.update(1)
            bar.set_postfix(done=counts["ok"], diverged=counts["diverged"], failed=counts["failed"])
    return counts
