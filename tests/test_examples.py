"""A committed example report re-renders to itself: the same page and the same pictures. When the
figure code changes what a report shows, this fails until the examples are re-rendered (`python -m analysis.examples`)
and committed, so that no committed report shows what today's code would not draw."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread

from analysis.examples import EXAMPLES, ROOT, present, render
from tests.test_task_defaults import IN_PROGRESS

RERENDER = "re-render and commit them: python -m analysis.examples"


def _assert_rerenders(name: str, tmp_path: Path) -> None:
    committed = ROOT / EXAMPLES[name][2]
    render(name, tmp_path)
    fresh = {p.name for p in tmp_path.iterdir()}
    assert fresh == {p.name for p in committed.iterdir()}, f"{name}: other files than the committed report's; {RERENDER}"
    assert (tmp_path / "index.html").read_text() == (committed / "index.html").read_text(), f"{name}: the page changed; {RERENDER}"
    for png in sorted(n for n in fresh if n.endswith(".png")):
        new, old = imread(tmp_path / png), imread(committed / png)
        assert new.shape == old.shape, f"{name}/{png}: another size; {RERENDER}"
        # a few anti-aliased pixels may differ between freetype builds; a changed colour, label or line moves far more
        changed = np.abs(new - old).max(axis=-1) > 0.1
        assert changed.mean() < 1e-3, f"{name}/{png}: {changed.mean():.2%} of its pixels changed; {RERENDER}"


def test_the_quick_example_rerenders_to_itself(tmp_path):
    _assert_rerenders("quick", tmp_path)


# A study still landing (tests/test_task_defaults.py's IN_PROGRESS) gains runs between its report's
# renders; its report is re-rendered and guarded once it has landed.
LARGEST = {"design_space", "design_space_v2", "report"}  # about a minute each on an AVX2 core: kept out of CI's time


@pytest.mark.slow
@pytest.mark.parametrize("name", [n for n in present() if n not in {"quick", *IN_PROGRESS, *LARGEST}])
def test_every_committed_report_rerenders_to_itself(name, tmp_path):
    _assert_rerenders(name, tmp_path)


@pytest.mark.reports
@pytest.mark.parametrize("name", sorted(LARGEST & set(present())))
def test_the_largest_committed_reports_rerender_to_themselves(name, tmp_path):
    _assert_rerenders(name, tmp_path)


def test_every_committed_report_is_an_example():
    listed = subprocess.run(["git", "ls-files", "results/*index.html"], cwd=ROOT, capture_output=True, text=True)
    if listed.returncode != 0:
        pytest.skip("not a git checkout: which reports are committed is unknown")
    folders = {str(Path(p).parent) for p in listed.stdout.split()}  # committed ones: yours under results/local are not
    assert "results/quick/report" in folders
    assert folders <= {out for _, _, out in EXAMPLES.values()}, "a committed report that analysis/examples.py does not re-render"
