"""The paper's figures, each one function over a query's DataFrame, returning a matplotlib Figure.

Colours are the paper's: darkUT (best), apricot (runner-up), darkUT_B (dark blue).
Missing cells of a partial study are drawn as hatched "n/a" slots, never dropped.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib.figure import Figure  # Figure, not pyplot: no global state, no window, files only (Agg)
from matplotlib.patches import Rectangle

from analysis.scores import COMBINATION, TIE_DECIMALS
from recipe.options import AXES, DECOMPOSITIONS, Option

BEST, RUNNER_UP, OTHER, MISSING_EDGE = "#BF5700", "#FFD7B8", "#CFCFC4", "#9A9A9A"
DARK_BLUE, DARK_GREY = "#005F86", "#333F48"
RANK_COLOURS = {1: BEST, 2: RUNNER_UP}
OTHER_COLOURS = ["#1B9E77", "#D95F02", "#7570B3", "#E7298A", "#66A61E", "#E6AB02", "#A6761D", "#666666", "#1F78B4", "#B2182B"]
LINE_STYLES = ["-", "--", ":", "-.", (0, (5, 1)), (0, (3, 1, 1, 1, 1, 1))]


VALUE_LABEL_SIZE = 8  # points: legible at the report page's width (a 2-task figure is shown about 1,100 px wide)


CONFIDENCE = 0.95  # a best or runner-up mark below this share of resamples is drawn unresolved (analysis.ranking)
UNRESOLVED = {1: "#E8A97A", 2: "#FFEEDD"}  # lighter best / runner-up, hatched


def _mark(row) -> tuple[float, str]:
    """A ranked bar's probability of its mark (P(best) for the best, P(top 2) for the runner-up; NaN
    where the frame has none) and its gid: rank1 / rank2, with `_unresolved` below CONFIDENCE."""
    p = getattr(row, "p_best" if row.rank == 1 else "p_top2", float("nan"))
    unresolved = not np.isnan(p) and p < CONFIDENCE
    return p, f"rank{row.rank}" + ("_unresolved" if unresolved else "")


def _draw_bars(ax, positions, rows: pd.DataFrame, horizontal: bool = False, width: float = 0.85, upright: bool = False) -> None:
    """Bars coloured by rank; missing ones as a hatched empty slot labelled n/a; incomplete ones
    hatched. The best and runner-up values are written at the bar's end, "tie" where a rank is shared;
    where `rows` carry rank probabilities (analysis.ranking: p_best, p_top2), the label adds the mark
    and its probability (`0.58 best 0.71`) and a mark below CONFIDENCE is drawn lighter and dotted.
    `upright`: vertical bars wide enough for level labels (the top panel), which need less headroom."""
    bar = ax.barh if horizontal else ax.bar
    finite = rows["score"].dropna()
    low = min(0.0, finite.min()) if len(finite) else 0.0
    high = max(finite.max(), 0.0) if len(finite) else 1.0
    shared = rows.loc[rows["rank"] > 0, "rank"].value_counts()
    for pos, row in zip(positions, rows.itertuples(), strict=True):
        if np.isnan(row.score):
            bar(pos, high - low, width, low, color="white", edgecolor=MISSING_EDGE, hatch="xx", linewidth=0.5, gid="missing")
            middle = (low + high) / 2
            xy = (middle, pos) if horizontal else (pos, middle)
            ax.text(
                *xy,
                "n/a",
                rotation=0 if horizontal else 90,
                ha="center",
                va="center",
                fontsize=VALUE_LABEL_SIZE - 1,
                color=DARK_GREY,
                bbox={"facecolor": "white", "edgecolor": "none", "pad": 0.5},
            )
            continue
        p, gid = _mark(row) if row.complete and row.rank in RANK_COLOURS else (float("nan"), f"rank{row.rank}")
        unresolved = gid.endswith("_unresolved")
        bar(
            pos,
            row.score,
            width,
            color=(UNRESOLVED if unresolved else RANK_COLOURS).get(row.rank, OTHER),
            edgecolor=DARK_GREY,
            linewidth=0.4,
            hatch="//" if not row.complete else ".." if unresolved else None,
            gid=gid if row.complete else "incomplete",
        )
        if row.rank in RANK_COLOURS:
            xy = (row.score, pos) if horizontal else (pos, row.score)
            label = f"{row.score:.{TIE_DECIMALS}f}" + (" tie" if shared.get(row.rank, 0) > 1 else "")
            if not np.isnan(p):
                mark = "best" if row.rank == 1 else "top-2"
                label += f"\n{mark}\n{p:.2f}" if upright else f" {mark} {p:.2f}"  # level labels: narrow lines, neighbours close by
            ax.annotate(
                label,
                xy,
                xytext=(3, 0) if horizontal else (0, 2),
                textcoords="offset points",
                fontsize=VALUE_LABEL_SIZE - (upright and not np.isnan(p)),
                linespacing=1.0,
                rotation=0 if horizontal or upright else 90,  # level labels of narrow neighbouring bars would overlap
                ha="left" if horizontal else "center",
                va="center" if horizontal else "bottom",
                gid="value",
            )
    # room for the labels inside the frame (longer with a probability)
    room = (0.45 if horizontal else 0.3 if upright else 0.35) * ((3.0 if upright else 1.8) if "p_best" in rows else 1.0)
    (ax.set_xlim if horizontal else ax.set_ylim)(min(low, 0.0), high + (high - low) * room)


LEGEND = {  # gid of a drawn bar -> (swatch, label); the legend lists only those drawn
    "rank1": (dict(color=BEST), "best"),
    "rank1_unresolved": (dict(facecolor=UNRESOLVED[1], edgecolor=DARK_GREY, hatch=".."), f"best, unresolved (P(best) < {CONFIDENCE})"),
    "rank2": (dict(color=RUNNER_UP), "runner-up"),
    "rank2_unresolved": (
        dict(facecolor=UNRESOLVED[2], edgecolor=DARK_GREY, hatch=".."),
        f"runner-up, unresolved (P(top 2) < {CONFIDENCE})",
    ),
    "rank0": (dict(color=OTHER), "other"),
    "missing": (dict(facecolor="white", edgecolor=MISSING_EDGE, hatch="xx"), "n/a (no runs)"),
    "incomplete": (dict(facecolor=OTHER, edgecolor=DARK_GREY, hatch="//"), "incomplete (a dataset or cell absent)"),
}


def _drawn_legend(fig: Figure) -> tuple[list, list[str]]:
    drawn = {p.get_gid() for ax in fig.get_axes() for p in ax.patches}
    drawn |= {"rank0" for g in drawn if g and g.startswith("rank") and g not in LEGEND}
    kept = [g for g in LEGEND if g in drawn]
    return [Rectangle((0, 0), 1, 1, **LEGEND[g][0]) for g in kept], [LEGEND[g][1] for g in kept]


def option_colour(axis: str, name: str, i: int = 0) -> str:
    """An option's own colour (its file's `colour`), the same in every figure; an option that
    declares none, or a name no axis knows, gets the i-th of OTHER_COLOURS."""
    registry = AXES.get(axis)
    colour = registry.declared(name).colour if registry is not None and name in registry else Option.colour
    return colour if colour != Option.colour else OTHER_COLOURS[i % len(OTHER_COLOURS)]


def decomposition_colour(name: str, i: int = 0) -> str:
    return option_colour("decomposition", name, i)


def _main_positions(n_dec: int, n_value: int, n_ext: int) -> tuple[list[float], list[float]]:
    """x of each bar (decomposition-major, extraction innermost) and of the (decomposition, value
    learning) pairs above them, so the top panel lines up."""
    group = n_value * n_ext + 1
    bars = [d * group + v * n_ext + e for d in range(n_dec) for v in range(n_value) for e in range(n_ext)]
    pairs = [d * group + v * n_ext + (n_ext - 1) / 2 for d in range(n_dec) for v in range(n_value)]
    return bars, pairs


def _ordered(df: pd.DataFrame, keys: list[str]) -> pd.DataFrame:
    """Rows in figure order: each axis's registered order, then unregistered names."""
    return df.sort_values(keys, key=lambda s: s.map(AXES[s.name].sort_key)).reset_index(drop=True)


def main_figure(bars: pd.DataFrame, top: pd.DataFrame, right: pd.DataFrame, title: str = "") -> Figure:
    """(a) Per task: a bar per combination of the options the runs hold (scores.main_bars), the top
    panel marginalized over extraction and the right panel over value learning (scores.marginal)."""
    tasks = list(dict.fromkeys(bars["task"]))
    cols = min(2, len(tasks))
    rows_n = -(-len(tasks) // cols)
    fig = Figure(figsize=(8.5 * cols, 5.2 * rows_n), layout="constrained")
    subfigs = fig.subfigures(rows_n, cols, squeeze=False).ravel()
    decompositions, n_value, n_ext = (sorted(bars[a].unique(), key=AXES[a].sort_key) for a in COMBINATION)
    n_value, n_ext = len(n_value), len(n_ext)
    xs, pairs = _main_positions(len(decompositions), n_value, n_ext)
    for subfig, task in zip(subfigs, tasks, strict=False):
        b = _ordered(bars[bars["task"] == task], COMBINATION)
        t = _ordered(top[top["task"] == task], ["decomposition", "value_learning"])
        r = _ordered(right[right["task"] == task], ["decomposition", "extraction"])
        grid = subfig.add_gridspec(2, 2, height_ratios=[1, 3], width_ratios=[4, 1.3])
        ax_main, ax_top, ax_right = subfig.add_subplot(grid[1, 0]), subfig.add_subplot(grid[0, 0]), subfig.add_subplot(grid[1, 1])
        _draw_bars(ax_main, xs, b)
        ax_main.set_xticks(xs, [f"{v}·{e}" for v, e in zip(b["value_learning"], b["extraction"], strict=True)], rotation=90, fontsize=8)
        per_group = n_value * n_ext
        for d, name in enumerate(decompositions):  # group labels under the bars
            ax_main.text(
                np.mean(xs[d * per_group : (d + 1) * per_group]),
                -0.32,
                DECOMPOSITIONS.label(name),
                transform=ax_main.get_xaxis_transform(),
                ha="center",
                fontsize=9,
                fontweight="bold",
            )
        ax_main.set_ylabel(f"best {b['score_kind'].iloc[0]}")
        _draw_bars(ax_top, pairs, t, width=1.7, upright=True)
        ax_top.set_xlim(ax_main.get_xlim())
        ax_top.set_xticks([])
        ax_top.set_ylabel("mean over\nextraction", fontsize=8)
        ys = list(range(len(r)))[::-1]
        _draw_bars(ax_right, ys, r, horizontal=True)
        ax_right.set_yticks(ys, [f"{d}·{e}" for d, e in zip(r["decomposition"], r["extraction"], strict=True)], fontsize=8)
        ax_right.set_xlabel("mean over\nvalue learning", fontsize=8)
        subfig.suptitle(task, fontweight="bold")
    handles, labels = _drawn_legend(fig)
    fig.legend(handles, labels, loc="outside lower center", ncols=len(labels), fontsize=9)
    fig.suptitle(title or "Best performance per design choice (best over the hyperparameters, mean over seeds and datasets)")
    return fig


def didactic_matrices(runs: pd.DataFrame) -> dict[str, tuple[np.ndarray, np.ndarray, int]]:
    """Per decomposition: mean and two standard deviations over seeds of the [3, 2, 2] Q_tot, and the seed count."""
    from recipe.envs.two_step import Q_TOT_COLUMNS as cols

    out = {}
    for decomposition, group in runs.dropna(subset=cols).groupby("decomposition"):
        q = group[cols].to_numpy(float).reshape(-1, 3, 2, 2)
        out[decomposition] = (q.mean(0), 2 * q.std(0), len(q))
    first = {"vdn": 0, "mix": 1}  # the paper's rows: VDN above Mix, then the others
    return dict(sorted(out.items(), key=lambda kv: (first.get(kv[0], 2), DECOMPOSITIONS.sort_key(kv[0]))))


def didactic_figure(runs: pd.DataFrame, title: str = "") -> Figure:
    """(b) The two-step game's learned Q_tot per state, mean ± 2 std over seeds, a row per decomposition."""
    from recipe.envs.two_step import STATE_NAMES

    matrices = didactic_matrices(runs)
    fig = Figure(figsize=(9, 3 * len(matrices)), layout="constrained")
    axes = fig.subplots(len(matrices), 3, squeeze=False)
    means = [m for m, _, _ in matrices.values()]
    vmin, vmax = min(m.min() for m in means), max(m.max() for m in means)  # one colour scale for every panel
    for row, (decomposition, (mean, two_std, n)) in zip(axes, matrices.items(), strict=True):
        for s, ax in enumerate(row):
            ax.imshow(mean[s], cmap="Oranges", vmin=vmin, vmax=vmax)
            for a in (0, 1):
                for b in (0, 1):
                    ax.text(
                        b,
                        a,
                        f"{mean[s, a, b]:.2f}\n± {two_std[s, a, b]:.2f}",
                        ha="center",
                        va="center",
                        fontsize=10,
                        color="white" if mean[s, a, b] > (vmin + vmax) / 2 else "black",
                    )
            ax.set_xticks([0, 1], ["$u_B$=0", "$u_B$=1"])
            ax.set_yticks([0, 1], ["$u_A$=0", "$u_A$=1"])
            ax.set_title(f"{decomposition.upper()} ({n} seeds): {STATE_NAMES[s]}", fontsize=9)
    fig.suptitle(title or "Learned $Q_{tot}$ on the two-step game (mean ± 2 std over seeds)")
    return fig


def _decomposition_bars(ax, table: pd.DataFrame, decompositions: list[str]) -> None:
    """Per (task, dataset) of `table` a bar per decomposition, error bars from score_min to score_max;
    'n/a' where a decomposition has no row."""
    groups = list(dict.fromkeys(zip(table["task"], table["dataset"], strict=True)))
    width = 0.8 / len(decompositions)
    for i, decomposition in enumerate(decompositions):
        rows = table[table["decomposition"] == decomposition].set_index(["task", "dataset"]).reindex(groups)
        x = np.arange(len(groups)) + (i - (len(decompositions) - 1) / 2) * width
        err = np.vstack([rows["score"] - rows["score_min"], rows["score_max"] - rows["score"]])
        colour, label = decomposition_colour(decomposition, i), DECOMPOSITIONS.label(decomposition)
        ax.bar(x, rows["score"], width, yerr=err, capsize=2, color=colour, label=label, edgecolor=DARK_GREY, linewidth=0.4)
        for xi in x[rows["score"].isna().to_numpy()]:
            ax.text(xi, 0, "n/a", rotation=90, ha="center", va="bottom", fontsize=6, color=MISSING_EDGE)
    ax.set_xticks(range(len(groups)), [f"{t}\n{d.rsplit('/', 1)[-1]}" for t, d in groups], fontsize=8)


def _score_label(table: pd.DataFrame) -> str:
    return table["score_kind"].iloc[0] if "score_kind" in table else "score"


def discrete_figure(table: pd.DataFrame, title: str = "") -> Figure:
    """(d) Discrete control: per (task, dataset) a bar per decomposition (its best configuration),
    error bars from the minimum to the maximum over seeds. `table`: scores.cells rows, best per decomposition."""
    groups = table[["task", "dataset"]].drop_duplicates()
    fig = Figure(figsize=(max(6.5, 1.8 * len(groups)), 3.8), layout="constrained")
    ax = fig.subplots()
    decompositions = sorted(table["decomposition"].unique(), key=DECOMPOSITIONS.sort_key)
    _decomposition_bars(ax, table, decompositions)
    ax.set_ylabel(_score_label(table))
    ax.legend(fontsize=8, ncols=len(decompositions))
    ax.set_title(title or "Discrete control (error bars: min-max over seeds)")
    return fig


def compatibility_figure(table: pd.DataFrame, title: str = "") -> Figure:
    """The paper's "Compatibility of Mix": one panel per prior algorithm, per (task, dataset) its own
    decomposition beside Mix; bars = mean over seeds, error bars = min to max over seeds.
    `table`: one row per (algorithm, task, dataset, decomposition) with score, score_min, score_max."""
    algorithms = list(dict.fromkeys(table["algorithm"]))
    fig = Figure(figsize=(max(6.5, 3.4 * len(algorithms)), 3.6), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(algorithms), sharey=True))
    for ax, algorithm in zip(axes, algorithms, strict=True):
        rows = table[table["algorithm"] == algorithm]
        own_first = sorted(rows["decomposition"].unique(), key=lambda d: (d == "mix", DECOMPOSITIONS.sort_key(d)))
        _decomposition_bars(ax, rows, own_first)
        ax.set_title(algorithm, fontsize=10)
        ax.legend(fontsize=8)
    axes[0].set_ylabel(_score_label(table))
    fig.suptitle(title or "Compatibility of Mix (error bars: min-max over seeds)", fontsize=10)
    return fig


def aggregates_figure(table: pd.DataFrame, by: str, title: str = "") -> Figure:
    """rliable's four aggregates per option of `by`, each a point with its 95% CI (one panel each)."""
    from analysis.scores import AGGREGATES

    options = list(table[by])
    fig = Figure(figsize=(3.0 * len(AGGREGATES), 0.45 * len(options) + 1.4), layout="constrained")
    axes = fig.subplots(1, len(AGGREGATES), sharey=True)
    for ax, name in zip(axes, AGGREGATES, strict=True):
        for i, row in enumerate(table.itertuples(index=False)):
            value, low, high = getattr(row, name), getattr(row, f"{name}_low"), getattr(row, f"{name}_high")
            colour = option_colour(by, str(getattr(row, by)), i)
            ax.plot([low, high], [i, i], color=colour, linewidth=6, alpha=0.45, solid_capstyle="butt")
            ax.plot([value], [i], "|", color="black", markersize=14)
        ax.set_title(name.replace("_", " ").upper() if name == "iqm" else name.replace("_", " ").capitalize(), fontsize=10)
        ax.set_yticks(range(len(options)), [_label(by, o) for o in options])
        ax.grid(axis="x", alpha=0.3)
    axes[0].invert_yaxis()
    fig.supxlabel("normalized score (optimality gap: lower is better)", fontsize=10)
    if title:
        fig.suptitle(title)
    return fig


def improvement_figure(table: pd.DataFrame, title: str = "") -> Figure:
    """P(X > Y) per comparison with its 95% CI; 0.5 = no difference."""
    fig = Figure(figsize=(6.0, 0.5 * len(table) + 1.2), layout="constrained")
    ax = fig.subplots()
    for i, row in enumerate(table.itertuples(index=False)):  # coloured by X, the option said to improve
        ax.plot([row.low, row.high], [i, i], color=option_colour(row.axis, row.x, i), linewidth=7, alpha=0.45, solid_capstyle="butt")
        ax.plot([row.probability], [i], "|", color="black", markersize=16)
    ax.axvline(0.5, color=DARK_GREY, linestyle="--", linewidth=0.8)
    ax.set_yticks(range(len(table)), [f"P({_label(r.axis, r.x)} > {_label(r.axis, r.y)})" for r in table.itertuples()])
    ax.set_xlim(0, 1)
    ax.invert_yaxis()
    ax.set_xlabel("probability of improvement (rliable), 95% CI")
    ax.grid(axis="x", alpha=0.3)
    if title:
        ax.set_title(title)
    return fig


def profiles_figure(profiles: dict[str, tuple], title: str = "") -> Figure:
    """Performance profiles per axis: (taus, per-option fraction of runs above tau, CIs) -> one panel each."""
    fig = Figure(figsize=(4.2 * len(profiles), 3.4), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(profiles)))
    for ax, (axis, (taus, curves, cis)) in zip(axes, profiles.items(), strict=True):
        for i, (option, curve) in enumerate(curves.items()):
            colour = option_colour(axis, option, i)
            line = ax.plot(taus, curve, label=_label(axis, option), color=colour, linestyle=LINE_STYLES[i % len(LINE_STYLES)])[0]
            ax.fill_between(taus, cis[option][0], cis[option][1], color=line.get_color(), alpha=0.15, linewidth=0)
        ax.set_xlabel("normalized score tau")
        ax.set_ylabel("fraction of runs with score > tau")
        ax.set_title(axis.replace("_", " "))
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    if title:
        fig.suptitle(title)
    return fig


def _label(axis: str, option: str) -> str:
    registry = AXES.get(axis)
    return registry.label(option) if registry is not None and option in registry.names() else str(option)


def baseline_figure(table: pd.DataFrame, title: str = "") -> Figure:
    """Per task both have, the baseline's algorithms (grey) beside our design cells (blue), raw returns."""
    tasks = list(dict.fromkeys(table["task"]))
    fig = Figure(figsize=(6.5 * len(tasks), 0.28 * table.groupby("task").size().max() + 1.5), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(tasks)))
    for ax, task in zip(axes, tasks, strict=True):
        rows = table[table["task"] == task].sort_values(["source", "episode_return"])
        colours = [OTHER if s == "baseline" else DARK_BLUE for s in rows["source"]]
        ax.barh(range(len(rows)), rows["episode_return"], color=colours)
        ax.set_yticks(range(len(rows)), [f"{m} ({s})" for m, s in zip(rows["method"], rows["source"], strict=True)], fontsize=7)
        ax.set_title(task)
        ax.set_xlabel("team return (raw)")
        ax.grid(axis="x", alpha=0.3)
    if title:
        fig.suptitle(title)
    return fig
