"""Analysis of a results store: `load(path)` gives `.runs` and `.curves` DataFrames; `scores`
selects hyperparameters and aggregates (with IQM and bootstrap CIs), `figures` draws the
paper's figures, `report` renders them into one HTML page (`recipe report`)."""

from analysis.results import Results, load

__all__ = ["Results", "load"]
