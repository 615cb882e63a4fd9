"""`recipe report RESULTS_DIR --out DIR`: every figure whose data the store has (PNG and PDF),
tables, the completion state of the study and provenance, in `DIR/index.html`; the page says
which figures it skipped and why. No script, no network: a folder that opens from disk.
"""

from __future__ import annotations

import dataclasses
import html
import re
import time
from pathlib import Path

import pandas as pd

from analysis import (
    figures,
    report_figures,  # noqa: F401 (the package's figures register on import)
    scores,
)
from analysis.report_figures import RESAMPLES, _table
from analysis.results import Results, load, split_by_content
from analysis.sections import Section, Skip, registered, unique_names

SWEEPS = Path(__file__).resolve().parent.parent / "sweeps"


def completion(results: Results, spec_path: Path | None) -> tuple[str, pd.DataFrame | None, dict[str, int]]:
    """Counts of done / diverged / stale / failed (and missing / not in the spec, with the study's spec), and per
    axis value how many of its runs are in each state the study has."""
    stored = results.runs.set_index("run_id")["status"]
    if spec_path is None:
        counts = stored.value_counts().to_dict()
        return "no study spec found: missing runs unknown (pass --spec)", None, {k: int(v) for k, v in counts.items()}
    from sweeps.expand import expand
    from sweeps.spec import load_spec

    spec = load_spec(spec_path)
    if getattr(spec, "search", None):  # a search chooses its runs as it goes: no fixed list to compare with
        counts = stored.value_counts().to_dict()
        return f"{spec_path} is a search: missing runs unknown", None, {k: int(v) for k, v in counts.items()}
    from analysis.adaptive import is_adaptive, runs_now
    from sweeps.plan import STATES, dataset_changes, run_states, state_counts
    from sweeps.run_table import RunTable

    configs = runs_now(spec, results.runs) if is_adaptive(spec) else expand(spec)  # adaptive: the seeds its results call for
    axes = [*spec.axes, "seed"]
    expected = pd.DataFrame([{"run_id": c.run_id(), **{k: str(a.get(k, "-")) for k in axes}} for c in configs for a in [c.active()]])
    recorded = [c for c in ("status", "dataset_version", "dataset_checksum") if c in results.runs]
    rows = results.runs.set_index("run_id")[recorded].fillna("").astype(str).to_dict("index")
    table = RunTable.of(configs, keep=False)
    states = run_states(table, stored.to_dict(), dataset_changes(table, rows))
    expected["state"] = expected["run_id"].map(states)
    counts = state_counts(states, stored.to_dict())
    # A stability study's diverged runs are finished results: each state the study has gets a column.
    shown_states = ["done", *(k for k in STATES if k != "done" and (expected["state"] == k).any())]
    rows = [
        {"axis": axis, "value": value, **{k: int((group["state"] == k).sum()) for k in shown_states}, "total": len(group)}
        for axis in axes
        for value, group in expected.groupby(axis, sort=False)
    ]
    shown = spec_path.resolve().relative_to(SWEEPS.parent) if spec_path.resolve().is_relative_to(SWEEPS.parent) else spec_path
    return f"against {shown} ({len(configs)} runs)", pd.DataFrame(rows), counts


def provenance(results: Results) -> pd.DataFrame:
    runs = results.runs
    names = ("code_version", "code_changes", "code_diff_sha", "python", "version_torch", "version_numpy", "version_pyarrow", "host")
    cols = [c for c in names if c in runs]
    if not cols:
        return pd.DataFrame()
    return runs.groupby(cols, dropna=False).size().rename("runs").reset_index()


def tier_versions(runs: pd.DataFrame) -> pd.Series:
    """Each run's built-tier version: recorded since tiers had versions, else known by its checksum."""
    from recipe.data.meta import version_of

    recorded = runs["dataset_version"] if "dataset_version" in runs else pd.Series("", index=runs.index)
    pairs = runs[["task", "dataset_checksum"]].drop_duplicates()
    known = {(t, c): version_of(t, c) for t, c in pairs.itertuples(index=False)}
    looked_up = pd.Series([known[(t, c)] for t, c in zip(runs["task"], runs["dataset_checksum"], strict=True)], index=runs.index)
    return recorded.where(recorded != "", looked_up)


def _find_spec(root: Path) -> Path | None:
    candidate = SWEEPS / f"{root.resolve().name}.yaml"
    return candidate if candidate.is_file() else None


def _merged(stores: list[Results]) -> Results:
    """Several stores read as one (a report over several studies); run_ids are unique across them."""
    runs = pd.concat([r.runs for r in stores], ignore_index=True).drop_duplicates("run_id")
    files = {k: sum(r.files[k] for r in stores) for k in ("runs", "curves")}
    label = Path(" + ".join(str(r.root) for r in stores))
    return Results(label, runs, None, files, sum(r.duplicates for r in stores), sum(r.seconds for r in stores), sources=stores)


def _completions(stores: list[Results], specs: list[Path | None]):
    """One store: its completion. Several: each store's, with a `store` column, and the counts summed."""
    if len(stores) == 1:
        return completion(stores[0], specs[0])
    states, tables, totals = [], [], {}
    for store, spec in zip(stores, specs, strict=True):
        state, per_axis, counts = completion(store, spec)
        states.append(f"{store.root.name}: {', '.join(f'{k} {v}' for k, v in counts.items())} {state}")
        if per_axis is not None:
            tables.append(per_axis.assign(store=store.root.name))
        for k, v in counts.items():
            totals[k] = totals.get(k, 0) + v
    return "; ".join(states), (pd.concat(tables, ignore_index=True) if tables else None), totals


def baseline_section(results: Results, path: str | Path, metric: str | None = None) -> Section:
    """Published marl-eval results beside ours where the tasks match (skipped, with the reason, where
    the file has no return metric or none of its tasks is ours)."""
    from analysis.marl_eval import NoMetric, beside_ours, load_baseline

    try:
        baseline = load_baseline(path, metric)
    except NoMetric as exc:
        raise Skip(str(exc)) from None
    table = beside_ours(results.runs, baseline)
    chosen = " / ".join(scores.selected_over(results.runs)) or "settings"
    if table.empty:
        tasks = ", ".join(sorted(baseline["task"].unique())[:8])
        raise Skip(f"--baseline {path}: none of its tasks ({tasks}) matches a task or task/dataset of this store")
    return Section(
        "baseline",
        f"Beside published results: {Path(path).name}",
        figures.baseline_figure(table),
        f"Raw team returns on both sides, no normalisation: the baseline's per algorithm is the mean over its runs of the "
        f"run's absolute {baseline['metric'].iloc[0]} (marl-eval's absolute_metrics; the run's own last step where absent); "
        "ours per design cell "
        f"is the mean over seeds of the best evaluation during training, at the cell's best {chosen}. marl-eval's "
        "own plots min-max normalise over the values in a file, and our other figures use the paper's references "
        "(or the built tiers'): neither applies here. Compare only where the environments and datasets are the same.",
        [("Beside the baseline", _table(table))],
    )


def _linked_figures(page: Path) -> set[str]:
    """The image files a report page links (its own figures: plain names in its folder)."""
    if not page.exists():
        return set()
    return set(re.findall(r"(?:src|href)='([\w.-]+\.(?:png|pdf))'", page.read_text()))


def render_report(
    results_dir: str | Path | list,
    out_dir: str | Path,
    spec: str | Path | list | None = None,
    dpi: int = 110,
    baseline: str | Path | None = None,
    baseline_metric: str | None = None,
    resamples: int = RESAMPLES,
) -> dict:
    """Write `out_dir/index.html` and its images from one results store or several (with one spec
    per store, or none), and a published marl-eval file's results beside ours (`baseline`); return
    what was rendered and skipped, and the timings."""
    start = time.perf_counter()
    dirs = list(results_dir) if isinstance(results_dir, list | tuple) else [results_dir]
    specs = list(spec) if isinstance(spec, list | tuple) else [spec] * len(dirs)
    if len(specs) != len(dirs):
        raise ValueError(f"give one --spec per results store ({len(dirs)} stores, {len(specs)} specs) or none")
    stores = [load(d) for d in dirs]
    results = stores[0] if len(stores) == 1 else _merged(stores)
    split, split_notes = split_by_content(results.runs)  # one dataset name, two contents: never one bar
    results = dataclasses.replace(results, runs=split)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    spec_paths = [Path(sp) if sp else _find_spec(store.root) for sp, store in zip(specs, stores, strict=True)]
    skipped = []
    built = []
    for label, build, resampled in registered():
        try:
            if results.runs.empty:
                raise Skip("the store has no finished runs yet")
            built += [(label, s) for s in (build(results, resamples) if resampled else build(results))]
        except Skip as reason:
            skipped.append((label, str(reason)))
    if baseline is not None:
        try:
            built.append(("baseline", baseline_section(results, baseline, baseline_metric)))
        except Skip as reason:
            skipped.append(("baseline", str(reason)))
    unique_names(built)
    sections = [s for _, s in built]
    drawn = {f"{s.name}.{ext}" for s in sections if s.figure is not None for ext in ("png", "pdf")}
    for s in sections:
        if s.figure is not None:
            s.figure.savefig(out / f"{s.name}.png", dpi=dpi)
            if s.figure.get_layout_engine() is not None:
                s.figure.set_layout_engine("none")  # the PNG's layout, kept: solving it again was a third of a PDF's time (AMD EPYC)
            s.figure.savefig(out / f"{s.name}.pdf", metadata={"CreationDate": None})  # re-renders of the same data: identical files
    # A figure the last render drew and this one skips would lie beside the new page as if current.
    for name in _linked_figures(out / "index.html") - drawn:
        (out / name).unlink(missing_ok=True)
    state, per_axis, counts = _completions(stores, spec_paths)
    page = _page(results, sections, skipped, state, per_axis, counts, split_notes)
    (out / "index.html").write_text(page)
    return {
        "index": str(out / "index.html"),
        "rendered": [s.name for s in sections if s.figure is not None],
        "skipped": [label for label, _ in skipped],
        "why_skipped": dict(skipped),
        "completion": counts,
        "load_seconds": results.seconds,
        "seconds": time.perf_counter() - start,
    }


CSS = """body{font-family:system-ui,sans-serif;max-width:1400px;margin:2em auto;padding:0 1em;color:#333F48}
h1,h2{color:#BF5700} img{max-width:100%;border:1px solid #ddd} table.data{border-collapse:collapse;font-size:12px;margin:.5em 0}
table.data td,table.data th{padding:2px 8px;border-bottom:1px solid #eee;text-align:right} .skipped{color:#9A9A9A} .warning{color:#BF5700}
details{margin:.5em 0} pre{background:#F5F4F0;padding:.5em}"""


def _page(results: Results, sections: list[Section], skipped, state, per_axis, counts, split_notes: list[str]) -> str:
    esc = html.escape
    parts = [
        f"<!doctype html><html><head><meta charset='utf-8'><title>Report: {esc(str(results.root))}</title>",
        f"<style>{CSS}</style></head><body><h1>Report of {esc(str(results.root))}</h1>",
    ]
    for note in split_notes:
        warning = f"<b>Warning</b>: {esc(note)} (a changed tier or dataset: see Datasets below)."
        parts.append(f"<p class='warning' id='datasets-split'>{warning}</p>")
    summary = ", ".join(f"{k} {v}" for k, v in counts.items())
    parts.append(f"<h2>Completion</h2><p id='completion'>{esc(summary)} &mdash; {esc(state)}.</p>")
    if per_axis is not None:
        parts.append(f"<details><summary>Runs per axis value, by state</summary>{_table(per_axis)}</details>")
    failed = results.runs[results.runs["status"] == "failed"]
    if len(failed):
        last = failed["error"].fillna("").str.strip().str.split("\n").str[-1]
        shown = failed.assign(error=last)[["run_id", "task", "dataset", *scores.COMBINATION, "seed", "error"]].head(50)
        parts.append(f"<details><summary>Failed runs ({len(failed)}, first 50)</summary>{_table(shown)}</details>")
    for s in sections:
        parts.append(f"<h2 id='{s.name}'>{esc(s.title)}</h2>")
        if s.figure is not None:
            parts.append(f"<a href='{s.name}.pdf'><img src='{s.name}.png' alt='{esc(s.title)}'></a>")
        parts.append(f"<p>{esc(s.caption)} (<a href='{s.name}.pdf'>PDF</a>)</p>" if s.figure is not None else f"<p>{esc(s.caption)}</p>")
        for heading, table in s.tables:
            parts.append(f"<details><summary>{esc(heading)}</summary>{table}</details>")
    parts.append("<h2>Skipped (data absent)</h2><ul id='skipped'>")
    parts += [f"<li class='skipped'><b>{esc(label)}</b>: {esc(reason)}</li>" for label, reason in skipped] or ["<li>nothing</li>"]
    parts.append("</ul><h2>Provenance</h2>")
    # Nothing on the page changes between two renders of the same store unless what it draws does (no
    # clock, no timings, no code version: `recipe report` prints those), so a committed report re-renders to itself.
    parts.append(
        f"<p>Drawn from {results.files['runs']} runs files and "
        f"{results.files['curves']} curves files ({len(results.runs)} runs, {results.curve_rows()} curve rows, "
        f"{results.duplicates} duplicate rows dropped)"
        + (" (many small files: `recipe sweep compact` merges them)" if results.files["runs"] > 1000 else "")
        + ".</p>"
    )
    parts.append(_table(provenance(results)))
    if "dataset_checksum" in results.runs:
        runs = results.runs.copy()
        for column in ("env_layout", "score_reference", "dataset_version"):
            runs[column] = runs[column].fillna("").astype(str) if column in runs else ""
        runs["dataset_version"] = tier_versions(runs)
        keys = ["task", "dataset", "dataset_version", "env_layout", "score_reference"]
        checksums = runs.groupby(keys)["dataset_checksum"].unique().map(", ".join)
        heading = (
            "Datasets: checksum, built tiers' version, the layout runs used and the reference that scored them "
            "(blank: recorded before layouts; version blank: not a built tier)"
        )
        versions = runs[runs["dataset_version"] != ""].groupby(["task", "dataset"])["dataset_version"].unique()
        if len(versions):
            shown = "; ".join(f"{t}/{d}: v{', v'.join(sorted(v))}" for (t, d), v in versions.items())
            parts.append(f"<p>Built tiers used: {esc(shown)}.</p>")
        parts.append(f"<details><summary>{heading}</summary>{_table(checksums.reset_index())}</details>")
    parts.append("</body></html>")
    return "\n".join(parts)
