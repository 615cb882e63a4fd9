"""Analysis of a results store: `load(path)` gives `.runs` and `.curves` DataFrames; `scores`
selects hyperparameters and aggregates (with IQM and bootstrap CIs), `figures` draws the
paper's figures, `report` renders them into one HTML page (`recipe report`)."""

__all__ = ["Results", "load"]


def __getattr__(name: str):
    # `from analysis import load` reads pandas and the store; `analysis.study` (sweep status) needs neither
    if name in __all__:
        from analysis import results

        return getattr(results, name)
    raise AttributeError(f"module 'analysis' has no attribute {name!r}")
