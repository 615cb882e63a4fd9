"""Validation is pure (issue 39): a RunConfig is built from its values alone, touching no file, so a
Ray worker rebuilds one without its own disk having a say; what is on a machine is a preflight's,
once per study, and a run whose dataset is missing where it runs fails in one line naming the host
and the path."""

from __future__ import annotations

import socket
from unittest import mock

import pytest

from recipe.cli import main
from recipe.config import RunConfig


def test_building_a_config_touches_no_file():
    given = [
        dict(task="2ant", dataset="/nowhere/at/all"),
        dict(task="2ant", dataset="medium", dataset_size=3000),
        dict(task="2ant", dataset="omiga/mamujoco/2ant/Expert"),
        dict(task="simple_spread", dataset="./relative/folder"),
    ]
    for values in given:
        RunConfig(**values)  # the tasks' own files (tiers.json) once, before the check
    with (
        mock.patch("os.stat", side_effect=AssertionError("a config touched the disk")),
        mock.patch("builtins.open", side_effect=AssertionError),
    ):
        for values in given:
            assert RunConfig(**values).run_id()


def test_a_dataset_name_that_is_no_quality_nor_path_is_still_refused_with_its_field():
    with pytest.raises(ValueError, match="dataset: 'expret' is not a dataset of task '2ant' \\(did you mean 'expert'\\?\\)"):
        RunConfig(task="2ant", dataset="expret")


def test_a_run_whose_dataset_is_missing_where_it_runs_fails_in_one_line_naming_the_host_and_path(tmp_path):
    from jobs.serial import execute

    missing = str(tmp_path / "gone")
    cfg = RunConfig(task="2ant", dataset=missing, num_updates=5, log_every=5, eval_every=5, eval_episodes=1, hidden_dim=16)
    (finished,) = execute([cfg])  # what a Ray worker runs, on its own disk
    assert finished.status == "failed"
    assert finished.row["error"] == f"FileNotFoundError: dataset {missing}: no such folder on {socket.gethostname()}"


def test_a_study_says_once_per_dataset_what_is_missing_here_and_plan_notes_it(tmp_path, capfd):
    spec = tmp_path / "s.yaml"
    fixed = f"{{task: 2ant, dataset: {tmp_path / 'gone'}, num_updates: 10}}"
    spec.write_text(f"name: s\nfixed: {fixed}\ngrid: {{decomposition: [vdn, mix]}}\nseeds: 1\n")
    store = tmp_path / "store"
    assert main(["sweep", "run", str(spec), "--results", str(store), "--executor", "serial", "--no-progress"]) == 3  # failed runs
    err = capfd.readouterr().err
    said = f"warning: dataset {tmp_path / 'gone'}: no such folder on {socket.gethostname()}"
    assert err.count(said) == 1 and "(2 runs of task 2ant): they will fail with it" in err
    assert main(["sweep", "plan", str(spec), "--results", str(store)]) == 0
    assert "note: dataset" in capfd.readouterr().err
