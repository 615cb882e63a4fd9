"""The package's report figures, each registered with `@figure` (analysis/sections.py) and drawn
by `render_report` (analysis/report.py) in label order: the main figure and its statistics, the
didactic matrices, the SVN analysis, discrete control, offline-to-online, learning curves, Mix's
compatibility and the paper's claims."""

from __future__ import annotations

import html
from pathlib import Path

import pandas as pd

from analysis import curve_figures, figures, scores
from analysis.results import Results
from analysis.sections import Section, Skip, figure
from recipe.options import AXES, EXTRACTIONS

SWEEPS = Path(__file__).resolve().parent.parent / "sweeps"


def _table(df: pd.DataFrame) -> str:
    return df.to_html(index=False, na_rep="n/a", float_format=lambda v: f"{v:.3f}", border=0, classes="data")


def _discrete_control(task: str) -> bool:
    """Whether a task's runs belong in the discrete-control figure (the task says: recipe/tasks.py)."""
    from recipe.tasks import get_task

    try:
        return get_task(task).discrete_control
    except ValueError:  # a task this checkout does not know
        return False


def _offline(runs: pd.DataFrame, discrete: bool) -> pd.DataFrame:
    runs = runs[(runs["mode"] == "offline") & (runs["task"].map(_discrete_control) == discrete)]
    return runs[runs["status"] != "failed"]


RESAMPLES = 2000  # `recipe report --resamples`: bootstrap resamples behind every rank probability


@figure("(a) main figure", resampled=True)
def main_section(results: Results, resamples: int = RESAMPLES) -> list[Section]:
    runs = _offline(results.runs, discrete=False)
    if runs.empty:
        raise Skip("no finished offline runs on a continuous-control (or didactic) task")
    try:
        scores.main_bars(runs)
    except ValueError as exc:  # runs that differ in a setting beside the design axes and alpha (num_updates, say)
        raise Skip(str(exc)) from None
    chosen = scores.select(scores.recipe_runs(runs))
    sections = [_main_figure_section(runs, "in_sample", resamples)]
    section = sections[0]
    if (chosen.groupby(["task", "dataset", *scores.DESIGN])["seed"].nunique() >= 2).all():
        sections.append(_main_figure_section(runs, "crossfit", resamples))
    else:
        section.caption += " No crossfit figure: a cell has one seed, so no other seed can choose for it."
    robust = scores.aggregates(chosen, ["task", *scores.COMBINATION], reps=200, names=("iqm",))  # a CI per cell: few reps suffice
    section.tables += [
        ("Robust view (rliable): IQM over the reporting seeds and datasets, 95% stratified bootstrap CI", _table(robust)),
        ("Chosen hyperparameters per task, dataset and combination", _table(scores.cells(chosen))),
    ]
    left_out = scores.unscored(runs)
    if len(left_out):
        columns = [c for c in ("task", "dataset", "env_layout") if c in left_out]
        counts = left_out.groupby(columns, dropna=False).size().reset_index(name="runs")
        section.caption += f" {len(left_out)} evaluated runs are left out: not scored (their dataset's layout has no reference)."
        section.tables.append(("Runs left out: no normalized score", _table(counts)))
    held = _held_out(runs)
    return sections + ([held] if held else []) + statistics_sections(chosen)


def selection_text(selection: str, over: list[str]) -> str:
    """The selection in words, naming the hyperparameters it chooses among (`scores.selected_over`)."""
    chosen = " / ".join(over)
    if selection == "in_sample":
        if not over:
            return "in-sample: one value of each hyperparameter, so nothing is chosen and no bar is optimistic"
        return f"in-sample, the paper's statistic: the same seeds choose {chosen} and report, so bars are optimistic"
    if not over:
        return "crossfit: one value of each hyperparameter, so the same bars as in-sample"
    return f"crossfit: each seed is scored at the {chosen} its cell's other seeds choose, so no seed scores its own choice"


def _main_figure_section(runs: pd.DataFrame, selection: str, resamples: int) -> Section:
    """The main figure under one selection, its marks carrying P(best) / P(top 2) over `resamples`
    bootstrap resamples of the seeds (analysis.ranking), and the paper's count with its interval."""
    from analysis import ranking

    d = ranking.draws(runs, selection, resamples)
    bars = ranking.rank_probabilities(d, ["task"])
    top = ranking.rank_probabilities(ranking.marginal(d, "extraction"), ["task"])
    right = ranking.rank_probabilities(ranking.marginal(d, "value_learning"), ["task"])
    label = "in-sample" if selection == "in_sample" else "crossfit"
    over = scores.selected_over(runs)
    title = f"Best performance per design choice ({label}: {scores.best_over(over)}, mean over seeds and datasets)"
    section = Section(
        "main" if selection == "in_sample" else "main_crossfit",
        "Best performance per design choice" + ("" if selection == "in_sample" else ", crossfit selection (no peeking)"),
        figures.main_figure(bars, top, right, title),
        "Runs at the recipe's normalization (mix: SVN, others: actor-side remedy). "
        f"Selection: {selection_text(selection, over)} ({scores.PAPER.describe(over)}). Each best and runner-up is labelled with "
        f"its value, its mark and the share of {resamples:,} bootstrap resamples of the seeds (within each cell, the whole "
        f"selection redone) in which it keeps that mark: P(best) for the best, P(top 2) for the runner-up; below "
        f"{figures.CONFIDENCE} it is drawn lighter and dotted (unresolved). Hatched 'n/a' slots: no runs; '//' bars: a "
        "dataset (or, for a marginal, a cell) is absent, so they are not ranked. Top panel: mean over extraction; right "
        "panel: mean over value learning.",
    )
    table = bars.assign(bar=bars["rank"].map({1: "best", 2: "runner-up"}).fillna("")).drop(columns="rank")
    section.tables.append((f"Bars ({label}; mean over datasets of the best-over-alpha mean over seeds), rank probabilities", _table(table)))
    ranks = scores.decomposition_ranks(d.bars)
    if ranks["decomposition"].nunique() > 1:
        per_config = ranks.pivot_table(index=["task", "value_learning", "extraction"], columns="decomposition", values="rank")
        heading = "Decompositions ranked within each configuration (the paper's count; 0: incomplete)"
        section.tables.append((heading, _table(per_config.reset_index())))
        chances = ranking.rank_probabilities(d, ranking.CONFIGURATION)
        chances["P(best) / P(top 2)"] = [
            "" if pd.isna(b) else f"{b:.2f} / {t:.2f}" for b, t in zip(chances["p_best"], chances["p_top2"], strict=True)
        ]
        each = chances.pivot_table(index=ranking.CONFIGURATION, columns="decomposition", values="P(best) / P(top 2)", aggfunc="first")
        section.tables.append(
            (
                f"Each decomposition's P(best) / P(top 2) within its configuration ({label}; equal at two decimals, two share a mark)",
                _table(each.reset_index()),
            )
        )
        if "mix" in set(ranks["decomposition"]):
            placed = ranking.placed(d, "mix")
            section.caption += (
                f" The paper's count ({label}): Mix is best in {placed['best']} and runner-up in {placed['runner_up']} of the "
                f"{placed['configurations']} configurations (task x value learning x extraction) every decomposition completed, ranked "
                f"against each other; values equal at two decimals tie. Best or runner-up: {placed['best_or_runner_up']} of "
                f"{placed['configurations']}, 95% interval [{placed['low']:.0f}, {placed['high']:.0f}] over the resamples; Mix's "
                f"top-2 membership is resolved (P >= {ranking.CONFIDENCE} or <= {1 - ranking.CONFIDENCE:.2f}) in "
                f"{placed['resolved']} of {placed['configurations']}."
            )
            count = pd.DataFrame(
                [{k: placed[k] for k in ("best", "runner_up", "best_or_runner_up", "low", "high", "mean", "resolved", "configurations")}]
            )
            section.tables.append((f"The paper's count with its 95% interval ({label})", _table(count)))
            section.tables.append((f"Mix per configuration: P(best), P(top 2), resolved ({label})", _table(placed["per_configuration"])))
    return section


def statistics_sections(chosen: pd.DataFrame) -> list[Section]:
    """rliable's view of the design axes over all tasks: aggregates per option, probability of
    improvement between options, performance profiles."""
    chosen = chosen.dropna(subset=["score"])
    axes = [a for a in scores.COMBINATION if chosen[a].nunique() > 1]
    if chosen.empty or not axes:
        return []
    # Aggregates and profiles add scores across tasks, which only normalized scores allow; a raw
    # return (the two-step game's 8) on the same axis would outweigh every normalized one.
    scored = chosen[chosen["score_kind"] == "normalized return"]
    raw = sorted(set(chosen["task"]) - set(scored["task"]))
    left_out = f" Left out, as they have no normalized score: {', '.join(raw)}." if raw else ""
    profiled = [a for a in axes if scored[a].nunique() > 1]  # the axes aggregates and profiles can compare
    out = []
    for axis in profiled:
        table = scores.aggregates(scored, [axis])
        order = {name: i for i, name in enumerate(AXES[axis].names())}
        table = table.sort_values(axis, key=lambda c: c.map(order)).reset_index(drop=True)
        out.append(
            Section(
                f"aggregates_{axis}",
                f"rliable aggregates per {axis.replace('_', ' ')}",
                figures.aggregates_figure(table, axis),
                f"Over the tasks with normalized scores ({', '.join(sorted(set(scored['task'])))}), their datasets and the "
                "other design axes at the chosen hyperparameters: IQM, mean, median and optimality gap (1 minus the mean "
                f"score clipped at 1) with 95% stratified bootstrap CIs (strata: task and dataset; rliable).{left_out}",
                [("Aggregates", _table(table))],
            )
        )
    improvement = scores.probability_of_improvement(chosen)
    if len(improvement):
        out.append(
            Section(
                "improvement",
                "Probability of improvement between design choices",
                figures.improvement_figure(improvement),
                "P(X > Y): the chance that a run of X outscores a run of Y on the same task, dataset and other design axes "
                "(rliable, Mann-Whitney U averaged over those strata), 95% stratified bootstrap CI. 0.5 = no difference. "
                "It compares runs within a task only, so raw and normalized scores may both count."
                + ("" if len(scored) else " Aggregates and performance profiles are not drawn: no task here has a normalized score."),
                [
                    ("Probability of improvement", _table(improvement)),
                    (
                        "Within each value learning (200 bootstrap reps)",
                        _table(scores.probability_of_improvement(chosen, 200, within="value_learning")),
                    ),
                ],
            )
        )
    if profiled:
        out.append(
            Section(
                "profiles",
                "Performance profiles",
                figures.profiles_figure({axis: scores.performance_profiles(scored, axis) for axis in profiled}),
                "The fraction of runs (over the tasks with normalized scores, their datasets and the other axes) whose "
                f"score exceeds tau, per option, with 95% stratified bootstrap bands (rliable's score distributions).{left_out}",
            )
        )
    return out


def _held_out(runs: pd.DataFrame) -> Section | None:
    """The held-out check of the selection: the first half of the seeds chooses, the rest reports."""
    seeds = sorted(runs["seed"].unique())
    if len(seeds) < 2:
        return None
    rule = scores.Selection(choose_seeds=tuple(int(s) for s in seeds[: len(seeds) // 2]))
    paper, held = scores.main_bars(runs), scores.main_bars(runs, rule)
    keys = ["task", *scores.COMBINATION]
    both = paper[keys + ["score"]].merge(held[keys + ["score"]], on=keys, suffixes=("_paper", "_held_out")).dropna()
    both["optimism"] = both["score_paper"] - both["score_held_out"]
    caption = rule.describe(scores.selected_over(runs))
    return Section("held_out", "Selection check: held-out seeds", None, caption, [("Paper rule vs held-out seeds", _table(both))])


@figure("(b) didactic Q_tot matrices")
def didactic_sections(results: Results) -> list[Section]:
    from recipe.envs.two_step import format_matrices

    runs = results.ok[results.ok["task"] == "two_step_game"]
    from recipe.envs.two_step import Q_TOT_COLUMNS

    if runs.empty or Q_TOT_COLUMNS[-1] not in runs or runs[Q_TOT_COLUMNS[-1]].isna().all():
        raise Skip("no finished two_step_game runs with learned Q_tot (q_tot_* columns)")
    sections = []
    for (value_learning, extraction), group in runs.groupby(["value_learning", "extraction"]):  # seeds of one setting per matrix
        matrices = figures.didactic_matrices(group)
        text = "\n\n".join(f"{d.upper()} ({n} seeds):\n{format_matrices(m, s)}" for d, (m, s, n) in matrices.items())
        payoff = group.groupby("decomposition")["eval_return_mean"].agg(lambda s: ", ".join(f"{v:g}" for v in s)).reset_index()
        sections.append(
            Section(
                f"didactic_{value_learning}_{extraction}",
                f"Two-step game: learned Q_tot ({value_learning}, {extraction})",
                figures.didactic_figure(
                    group, f"Learned $Q_{{tot}}$, two-step game, {value_learning} + {extraction} (mean ± 2 std over seeds)"
                ),
                "Each cell: mean and two standard deviations over seeds of min-over-heads Q_tot.",
                [("Q_tot matrices", f"<pre>{html.escape(text)}</pre>"), ("Greedy payoff per seed", _table(payoff))],
            )
        )
    return sections


@figure("(c) SVN analysis curves")
def svn_sections(results: Results) -> list[Section]:
    runs = results.runs[(results.runs["mode"] == "offline") & (results.runs["status"] != "failed")]
    mix = runs[runs["decomposition"] == "mix"]
    groups = [key for key, g in mix.groupby(["task", "dataset"]) if (g["normalization"] != "svn").any()]
    if not groups:
        raise Skip("no mix runs without SVN (the analysis compares mix with normalization none / actor / svn)")
    sections = []
    for task, dataset in groups:
        group = runs[(runs["task"] == task) & (runs["dataset"] == dataset)]
        curves = results.curves_of(group["run_id"], curve_figures.SVN_COLUMNS)
        keys = ["decomposition", "normalization", *(["freeze_mixer"] if "freeze_mixer" in group else []), "status"]
        counts = group.groupby(keys).size().rename("runs").reset_index()
        sections.append(
            Section(
                f"svn_{task}",
                f"Value-scale analysis: {task} / {dataset}",
                curve_figures.svn_figure(group, curves, f"Value-scale diagnostics on {task} / {dataset} (mean over seeds, band = min-max)"),
                "Mix without normalization, with the actor-side remedy and with SVN, beside the other decompositions.",
                [("Growth over training (median over seeds)", _table(_growth(group, curves))), ("Runs", _table(counts))],
            )
        )
    return sections


def _growth(runs: pd.DataFrame, curves: pd.DataFrame) -> pd.DataFrame:
    """Per variant, each diagnostic at the first and the last logged step, their ratio (the paper's
    question is whether it grows by orders of magnitude) and max |Q_tot|'s peak over training
    (a run that diverged and came back ends low); then the final score over seeds (mean, min, max)
    and how many runs diverged: the findings table of a stability study."""
    runs = runs.assign(variant=curve_figures._variant(runs))
    data = curves.merge(runs[["run_id", "variant"]], on="run_id").sort_values("step")
    measured = [c for c in ("q_tot_abs_max", "td_loss_raw", "mixer_gain_mean") if c in data and data[c].notna().any()]
    ends = data.groupby("run_id").agg(
        variant=("variant", "first"),
        **{f"{c} first": (c, "first") for c in measured},
        **{f"{c} last": (c, "last") for c in measured},
        **({"q_tot_abs_max peak": ("q_tot_abs_max", "max")} if "q_tot_abs_max" in measured else {}),
    )
    table = ends.groupby("variant").median(numeric_only=True)
    for c in measured:
        table[f"{c} x"] = table[f"{c} last"] / table[f"{c} first"]
    final = scores.with_score(runs, metric="final").groupby("variant")["score"].agg(["mean", "min", "max"]).add_prefix("final score ")
    diverged = runs.groupby("variant")["status"].agg(lambda s: f"{(s == 'diverged').sum()} of {len(s)}")
    table = table.join(final, how="outer").join(diverged.rename("diverged"), how="outer")
    return table.round(3).reset_index()


@figure("(d) discrete control")
def discrete_section(results: Results) -> list[Section]:
    runs = _offline(results.runs, discrete=True)
    if runs.empty:
        raise Skip("no finished offline runs on a discrete-control task (SMAX maps, simple_spread_discrete)")
    try:
        chosen = scores.select(scores.recipe_runs(runs))
    except ValueError as exc:  # runs that differ in a setting beside the design axes (an option's variants, say)
        raise Skip(str(exc)) from None
    per_cell = scores.cells(chosen).merge(scores.with_score(runs)[["task", "score_kind"]].drop_duplicates(), on="task")
    best = per_cell.sort_values("score", ascending=False).drop_duplicates(["task", "dataset", "decomposition"])
    best = best.sort_values(["task", "dataset", "decomposition"])
    caption = "Per decomposition its best (value learning, extraction, alpha) by mean over seeds; error bars: min and max over seeds."
    return [Section("discrete", "Discrete control", figures.discrete_figure(best), caption, [("Bars", _table(best))])]


PRIOR_ALGORITHMS = {o.name: o.stands_for for o in EXTRACTIONS.options() if o.stands_for}  # an extraction's published algorithm


def _with_variant(runs: pd.DataFrame) -> pd.Series:
    """Each run's extraction, with the settings of its own options (extraction, value learning)
    that differ between its runs in this store: one algorithm run two ways is two bars, not one."""
    from recipe.options import VALUE_LEARNING

    out = runs["extraction"].astype(str).copy()
    for (extraction, value), group in runs.groupby(["extraction", "value_learning"]):
        own = [*EXTRACTIONS.declared(extraction).owned(), *VALUE_LEARNING.declared(value).owned()]
        varying = [p for p in own if p in group and group[p].nunique() > 1]
        if varying:
            settings = group[varying].astype(str).apply(lambda r: ", ".join(f"{k}={v}" for k, v in r.items()), axis=1)
            out[group.index] = extraction + " (" + settings + ")"
    return out


@figure("(g) compatibility of Mix")
def compatibility_section(results: Results) -> list[Section]:
    runs = results.runs[(results.runs["mode"] == "offline") & results.runs["extraction"].isin(list(PRIOR_ALGORITHMS))]
    runs = scores.with_score(runs, metric="final")
    if runs.empty or runs.groupby("extraction")["decomposition"].nunique().max() < 2:
        raise Skip("no prior algorithm (extraction omiga or macflow) run with two decompositions")
    runs = runs.assign(extraction=_with_variant(runs))  # "omiga (omiga_grad_clip=1.0)" where a store holds both
    keys = ["extraction", "task", "dataset", "decomposition"]
    table = runs.groupby(keys).agg(
        score=("score", "mean"), score_min=("score", "min"), score_max=("score", "max"), seeds=("seed", "nunique"),
        score_kind=("score_kind", "first"), value_learning=("value_learning", "first"), normalization=("normalization", "first"),
    ).reset_index()  # fmt: skip
    extraction = table.pop("extraction").str.partition(" ")  # the option's name, then its variant
    table.insert(0, "algorithm", [f"{PRIOR_ALGORITHMS[n]} {v}".strip() for n, v in zip(extraction[0], extraction[2], strict=True)])
    pivot = table.pivot_table(index=["algorithm", "task", "dataset"], columns="decomposition", values="score").reset_index()
    caption = (
        "Each published algorithm with its own decomposition (OMIGA: lin, MAC-Flow: vdn) and with Mix (at the recipe's "
        "normalization, SVN); final evaluation, mean over seeds, error bars min-max. The SMAX stand-ins of the paper's "
        "SMACv1 maps, on marl-recipe's built tiers: the real SMAC needs the StarCraft II binary."
    )
    return [Section("compatibility", "Compatibility of Mix", figures.compatibility_figure(table), caption,
                    [("Mean score per decomposition", _table(pivot)), ("Bars", _table(table))])]  # fmt: skip


@figure("(e) offline-to-online")
def offline_to_online_section(results: Results) -> list[Section]:
    runs = results.ok[results.ok["mode"] == "offline_to_online"]
    if runs.empty:
        raise Skip("no finished offline_to_online runs")
    curves = results.curves_of(runs["run_id"], curve_figures.OFFLINE_TO_ONLINE_COLUMNS)
    caption = "Gradient steps scaled to [0, 1]; the dashed line is the last offline step (online fine-tuning after it)."
    return [Section("offline_to_online", "Offline-to-online", curve_figures.offline_to_online_figure(runs, curves), caption)]


@figure("(f) learning curves")
def learning_curves_section(results: Results) -> list[Section]:
    runs = results.runs[(results.runs["mode"] == "offline") & (results.runs["status"] != "failed")]
    curves = results.curves_of(runs["run_id"], curve_figures.EVAL_COLUMNS)
    if runs.empty or "eval_return_mean" not in curves or curves["eval_return_mean"].isna().all():
        raise Skip("no offline runs with evaluation rows in curves/")
    try:  # each design cell at its chosen hyperparameters
        runs = runs[runs["run_id"].isin(scores.select(runs)["run_id"])]
    except ValueError as exc:  # runs that differ in more than design and hyperparameters: nothing to choose between
        raise Skip(str(exc)) from None
    ablation = runs.groupby("decomposition")["normalization"].nunique().max() > 1  # more than the recipe's one per decomposition
    by = scores.COMBINATION + (["normalization"] if ablation else [])
    note = "each configuration at its chosen alpha (and expectile)"
    curves = curves[curves["run_id"].isin(runs["run_id"])]
    drawn = curve_figures.learning_curves_figure(runs, curves, by)
    return [Section("learning_curves", "Learning curves", drawn, f"Evaluation over training; {note}.")]


@figure("(h) the paper's claims", resampled=True)
def claims_section(results: Results, resamples: int = RESAMPLES) -> list[Section]:
    """The paper's claims measured on this store (analysis/claims, as `recipe claims`): statistic,
    95% interval over resampled seeds and verdict, in-sample and, where every cell has two seeds, crossfit."""
    from analysis.claims import Study, curve_columns, evaluate, seeds, shown

    runs = results.runs[results.runs["status"] != "failed"]
    curves = results.curves_of(runs["run_id"], curve_columns())
    name = results.root.name
    rows = [r for r in evaluate(Study(name, runs, curves, "in_sample", resamples)) if not r["absent"]]
    if not rows:
        raise Skip("no claim of the paper compares what this store holds (analysis/claims)")
    cross = {}
    if seeds(runs)[0] >= 2:
        cross = {r["claim"]: r for r in evaluate(Study(name, runs, curves, "crossfit", resamples))}

    table = pd.DataFrame(
        [
            {
                "claim": r["claim"],
                "in-sample": shown(r),
                "verdict": r["verdict"],
                "crossfit": shown(cross.get(r["claim"])),
                "crossfit verdict": cross[r["claim"]]["verdict"] if r["claim"] in cross else "n/a",
                "the paper": r["paper"],
                "parts resolved": f"{r['resolved']} of {r['parts']}",
                "what": r["detail"],
                "scale": r["scale"],
            }
            for r in rows
        ]
    )
    caption = (
        f"Each claim's statistic with its 95% interval over {resamples:,} bootstrap resamples of the seeds, and its verdict: "
        "agrees (the interval beyond the null, on the paper's side), disagrees (beyond it, on the other), unresolved (it "
        "holds the null), not tested at this scale (shorter or fewer seeds than the claim needs). `recipe claims` gives the same."
    )
    return [Section("claims", "The paper's claims on this store", None, caption, [("Claims", _table(table))])]
