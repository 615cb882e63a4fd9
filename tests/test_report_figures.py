"""Report figures register as options do (analysis/sections.py): a plugin's figure in
$RECIPE_OPTIONS reaches `recipe report`; a label twice and a section name two figures draw are refused."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from analysis import report  # noqa: F401 (the package's figures register on import)
from analysis.sections import Section, figure, registered, unique_names, unregister

ROOT = Path(__file__).resolve().parents[1]


def test_the_package_figures_are_registered_in_label_order():
    labels = [label for label, _, _ in registered()]
    assert labels[0] == "(a) main figure" and labels == sorted(labels) and "(h) the paper's claims" in labels


def test_a_figure_label_registered_twice_is_refused():
    def one(results):
        return []

    def other(results):
        return []

    figure("(z) toy")(one)
    try:
        assert figure("(z) toy")(one) is one  # the same function again (a module imported twice): no clash
        with pytest.raises(ValueError, match=r"report figure '\(z\) toy' is registered twice"):
            figure("(z) toy")(other)
    finally:
        unregister("(z) toy")


def test_two_figures_drawing_one_section_name_are_refused():
    built = [("(a) main figure", Section("main", "Main")), ("(z) mine", Section("main", "Mine"))]
    with pytest.raises(ValueError, match=r"report figure '\(z\) mine' draws a section named 'main', as '\(a\) main figure' does"):
        unique_names(built)
    unique_names([("(a) main figure", Section("main", "Main")), ("(z) mine", Section("mine", "Mine"))])


def test_a_plugin_figure_reaches_recipe_report(tmp_path):
    env = {**os.environ, "RECIPE_OPTIONS": "tests.figure_plugin", "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    out = tmp_path / "report"
    cmd = [sys.executable, "-m", "recipe.cli", "report", str(ROOT / "results" / "quick"), "--out", str(out), "--resamples", "20"]
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert (out / "runs_per_decomposition.png").is_file()
    assert "Runs per decomposition" in (out / "index.html").read_text()
