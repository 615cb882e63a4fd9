"""A new option is one file plus its registration: a toy decomposition and a toy extraction,
each from one file under tests/, run through `recipe train`, a small sweep and `recipe report`
with no other edit (the command line is called in this process, where they are registered)."""

from __future__ import annotations

import importlib
import json
import sys

import pyarrow.parquet as pq
import pytest

from recipe.cli import main
from recipe.config import RunConfig
from recipe.options import DECOMPOSITIONS, EXTRACTIONS


@pytest.fixture
def toys():
    for module in ("tests.toy_decomposition", "tests.toy_extraction"):
        sys.modules.pop(module, None)
        importlib.import_module(module)  # the registration
    yield
    DECOMPOSITIONS.unregister("wvdn")
    EXTRACTIONS.unregister("bc")


def test_toys_register_with_their_own_defaults_and_fields(toys):
    cfg = RunConfig(decomposition="wvdn", extraction="bc")
    assert cfg.normalization == "actor"  # Decomposition's default, declared nowhere else
    assert "awr_max_weight" not in cfg.active() and "mixer_embed_dim" not in cfg.active()
    assert "wvdn" in DECOMPOSITIONS.names() and EXTRACTIONS.names()[-1] == "bc"


def test_toys_train_sweep_and_report(toys, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    tiny = ["task=two_step_game", "num_updates=60", "log_every=20", "eval_every=60"]
    assert main(["train", *tiny, "decomposition=wvdn", "extraction=bc", "--json", "--no-progress"]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["status"] == "ok" and summary["eval_return_mean"] is not None

    spec = tmp_path / "toys.yaml"
    spec.write_text(
        "name: toys\nfixed: {task: two_step_game, num_updates: 60, log_every: 20, eval_every: 60}\n"
        "grid: {decomposition: [vdn, wvdn], extraction: [brac, bc]}\nseeds: 2\n"
    )
    results = tmp_path / "results"
    assert main(["sweep", "run", str(spec), "--results", str(results), "--executor", "serial", "--no-progress"]) == 0
    runs = pq.read_table(results / "runs").to_pandas()
    assert len(runs) == 8 and set(runs["status"]) == {"ok"}
    assert set(runs["decomposition"]) == {"vdn", "wvdn"} and set(runs["extraction"]) == {"brac", "bc"}

    assert main(["report", str(results), "--spec", str(spec)]) == 0
    report = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert "main" in report["rendered"]
    page = (results / "report" / "index.html").read_text()
    assert "wvdn" in page and "n/a" not in page.split("Bars (in-sample")[1].split("</table>")[0]  # the grid is the runs', no empty groups
