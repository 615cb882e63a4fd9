"""A report figure from outside the package, registered as options are: this module named in
$RECIPE_OPTIONS (tests/test_report_figures.py)."""

from __future__ import annotations

from matplotlib.figure import Figure

from analysis.sections import Section, Skip, figure


@figure("(i) runs per decomposition")
def runs_per_decomposition(results) -> list[Section]:
    counts = results.runs["decomposition"].value_counts().sort_index()
    if counts.empty:
        raise Skip("no runs")
    fig = Figure(figsize=(4, 3))
    fig.add_subplot().bar(counts.index, counts.values)
    return [Section("runs_per_decomposition", "Runs per decomposition", fig, "How many runs each decomposition has.")]
