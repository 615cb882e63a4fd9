"""The results store's compaction: fresh one-run files merge into parts that pandas reads as one
table, a crash at any step of a compaction loses and doubles nothing, and a leftover copy of a
compacted run is dropped."""

import os
from pathlib import Path

import pandas as pd
import pytest

from jobs.rows import Finished
from jobs.store import ResultsStore
from recipe.config import RunConfig


def _run(seed: int, **extra) -> Finished:
    cfg = RunConfig(task="two_step_game", seed=seed)
    row = {**cfg.model_dump(), "run_id": cfg.run_id(), "status": "ok", "code_version": "abc", "best_eval_normalized_mean": float(seed)}
    row.update(extra)
    curves = [{"run_id": cfg.run_id(), "step": step, "loss": 1.0 / step} for step in (10, 20)]
    return Finished(cfg.run_id(), row, curves)


def _fill(root, seeds) -> ResultsStore:
    store = ResultsStore(root)
    for seed in seeds:
        store.commit(_run(seed))
    return store


def _visible_ids(store: ResultsStore) -> list[str]:
    return pd.read_parquet(store.runs_dir)["run_id"].tolist() if store.files(store.runs_dir) else []


def test_compaction_merges_fresh_files_and_pandas_reads_every_run_once(tmp_path):
    store = _fill(tmp_path, range(10))
    assert len(store.files(store.runs_dir)) == 10
    assert store.compact() == {"runs": 10, "curves": 10}
    assert [p.name.startswith("part-") for p in store.files(store.runs_dir)] == [True]
    for seed in range(10, 13):  # the study goes on: fresh files beside the part
        store.commit(_run(seed))
    runs, curves = pd.read_parquet(store.runs_dir), pd.read_parquet(store.curves_dir)
    assert len(runs) == 13 == runs["run_id"].nunique() and sorted(runs["seed"]) == list(range(13))
    assert len(curves) == 26
    assert store.compact() == {"runs": 3, "curves": 3} and len(store.files(store.runs_dir)) == 2  # earlier parts are not rewritten
    assert store.compact(min_files=1, merge_parts=True) == {"runs": 2, "curves": 2} and len(store.files(store.runs_dir)) == 1
    assert sorted(pd.read_parquet(store.runs_dir)["seed"]) == list(range(13))
    assert not any(p.name.startswith(".") for p in store.runs_dir.iterdir()) and not (tmp_path / ".compacting").exists()


def test_runs_with_different_columns_compact_into_one_table(tmp_path):
    store = ResultsStore(tmp_path)
    store.commit(_run(0, q_tot_2_11=8.0))  # the two-step game's extra columns
    store.commit(_run(1))
    store.compact()
    runs = pd.read_parquet(store.runs_dir).set_index("seed")
    assert runs.loc[0, "q_tot_2_11"] == 8.0 and pd.isna(runs.loc[1, "q_tot_2_11"])


@pytest.mark.parametrize("crash_after", ["write", "move", "rename"])
def test_a_crash_at_any_step_of_a_compaction_loses_and_doubles_nothing(tmp_path, monkeypatch, crash_after):
    store = _fill(tmp_path, range(6))
    real_replace, calls = os.replace, {"n": 0}

    def crashing_replace(src, dst):
        # the compaction's renames: 6 moves into .compacting, then the part's rename
        calls["n"] += 1
        if crash_after == "write" and calls["n"] == 1:
            raise SystemExit("killed before moving anything")
        if crash_after == "move" and calls["n"] == 4:
            raise SystemExit("killed halfway through the moves")
        real_replace(src, dst)
        if crash_after == "rename" and str(dst).endswith(".parquet") and "part-" in str(dst):
            raise SystemExit("killed after the part's rename")

    monkeypatch.setattr(os, "replace", crashing_replace)
    with pytest.raises(SystemExit):
        store.compact()
    monkeypatch.setattr(os, "replace", real_replace)
    ids = _visible_ids(store)
    assert len(ids) == len(set(ids))  # never a run twice, even before the repair
    store.recover()
    assert not [p for p in store.runs_dir.iterdir() if p.name.startswith(".")]
    assert sorted(_visible_ids(store)) == sorted(_run(s).run_id for s in range(6))
    assert not (tmp_path / ".compacting").exists()
    store.compact(min_files=1, merge_parts=True)
    assert sorted(pd.read_parquet(store.runs_dir)["seed"]) == list(range(6))
    assert len(pd.read_parquet(store.curves_dir)) == 12


def test_a_run_committed_again_after_compaction_is_read_once_and_replaces_its_compacted_rows(tmp_path):
    store = _fill(tmp_path, range(3))
    store.compact()
    again = _run(1, best_eval_normalized_mean=99.0)  # the same run committed again (retried): the latest commit is the run
    store.commit(again)
    assert sorted(store.statuses()) == sorted(_run(s).run_id for s in range(3))
    assert store.read_runs().num_rows == 3
    assert store.compact(min_files=1) == {"runs": 2, "curves": 2}  # the fresh files and the part they supersede
    runs = pd.read_parquet(store.runs_dir)
    assert len(runs) == 3 and len(pd.read_parquet(store.curves_dir)) == 6 and len(store.files(store.runs_dir)) == 1
    assert runs.set_index("run_id").loc[again.run_id, "best_eval_normalized_mean"] == 99.0


def test_parts_merge_by_tier_so_a_long_study_keeps_few_files_and_every_run_once(tmp_path, monkeypatch):
    import jobs.store

    store = ResultsStore(tmp_path)
    counts = []
    for seed in range(64):  # a compaction after every commit: 64 parts of one run each, had parts never merged
        store.commit(_run(seed))
        store.compact(min_files=1)
        counts.append(len(store.files(store.runs_dir)))
    assert counts[:9] == [1, 2, 3, 4, 5, 6, 7, 1, 2]  # the eighth part of one run: eight merged into one of 8 (the next tier)
    assert counts[-1] == 1 and counts[-1] == len(store.files(store.curves_dir))  # eight of 8 merged into one of 64
    runs, curves = pd.read_parquet(store.runs_dir), pd.read_parquet(store.curves_dir)
    assert sorted(runs["seed"]) == list(range(64)) and len(curves) == 128 and not curves.duplicated(["run_id", "step"]).any()
    assert sorted(ResultsStore(tmp_path).statuses()) == sorted(runs["run_id"])  # a new reader's index agrees
    monkeypatch.setattr(jobs.store, "MAX_MERGE_CELLS", 0)  # parts too large together to merge stay apart
    for seed in range(64, 72):
        store.commit(_run(seed))
        store.compact(min_files=1)
    assert len(store.files(store.runs_dir)) == 9 and len(pd.read_parquet(store.runs_dir)) == 72


def test_a_crash_inside_a_tier_merge_loses_and_doubles_nothing(tmp_path, monkeypatch):
    store = ResultsStore(tmp_path)
    for seed in range(7):
        store.commit(_run(seed))
        store.compact(min_files=1)
    store.commit(_run(7))
    real_replace, renames = os.replace, []

    def crashing_replace(src, dst):
        real_replace(src, dst)
        if Path(dst).name.startswith("part-") and Path(dst).parent == store.runs_dir:
            renames.append(dst)
            if len(renames) == 2:  # the fresh file's part, then the tier merge's part: killed before its batch folder goes
                raise SystemExit("killed after the tier merge's rename")

    monkeypatch.setattr(os, "replace", crashing_replace)
    with pytest.raises(SystemExit):
        store.compact(min_files=1)
    monkeypatch.setattr(os, "replace", real_replace)
    ids = _visible_ids(store)
    assert len(ids) == len(set(ids)) == 8  # the merged part holds all eight; the parts it replaced are out of sight
    reopened = ResultsStore(tmp_path)
    assert sorted(reopened.statuses()) == sorted(_run(s).run_id for s in range(8))
    reopened.recover()
    assert sorted(_visible_ids(reopened)) == sorted(_run(s).run_id for s in range(8)) and not (tmp_path / ".compacting").exists()
    assert len(pd.read_parquet(reopened.curves_dir)) == 16  # curves untouched by the kill: 7 parts and the eighth run's fresh file


def test_runs_committed_together_are_each_whole_and_a_crash_before_their_rows_commits_none(tmp_path, monkeypatch):
    store = ResultsStore(tmp_path)
    real_replace, renames = os.replace, []

    def crashing_replace(src, dst):
        renames.append(Path(dst).parent.name)
        if len(renames) == 3:  # both curves files renamed, then killed before the first row's
            raise SystemExit("killed between the curves and the rows")
        real_replace(src, dst)

    monkeypatch.setattr(os, "replace", crashing_replace)
    with pytest.raises(SystemExit):
        store.commit(_run(0), _run(1))
    monkeypatch.setattr(os, "replace", real_replace)
    assert renames == ["curves", "curves", "runs"] and store.statuses() == {}  # no row: neither run is committed
    assert not [p for d in (store.runs_dir, store.curves_dir) for p in d.iterdir() if p.name.startswith(".")]  # no temporary left
    store.commit(_run(0), _run(1))  # trained again, committed together
    store.compact(min_files=1)
    assert sorted(store.statuses()) == sorted(_run(s).run_id for s in (0, 1))
    curves = pd.read_parquet(store.curves_dir)
    assert len(curves) == 4 and not curves.duplicated(["run_id", "step"]).any()
