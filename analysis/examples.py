"""The committed example reports: the stores and specs each is drawn from, and its folder.

`python -m analysis.examples [NAME ...]` re-renders them (all by default) from the repository
root, with the relative paths the pages name. A report page holds no clock, timing or code
version, so a re-render changes nothing unless what it shows does; tests/test_examples.py checks
that, and fails, naming this command, when the code changed a committed report's figures or
tables and it was not re-rendered.
"""

from __future__ import annotations

import argparse
import contextlib
from pathlib import Path

from tqdm import tqdm

ROOT = Path(__file__).resolve().parent.parent

_ALONE = [
    "didactic", "svn_ablation", "svn_long", "design_space", "design_space_v2", "mix_longer", "mixer_stability_2ant",
    "mixer_stability_6halfcheetah", "offline_to_online", "discrete", "compatibility_small", "svn_200k", "design_space_10x",
    "didactic_adaptive", "extraction_stability",
]  # fmt: skip
_SPEC = {
    "didactic": "sweeps/didactic.yaml",
    "didactic_adaptive": "sweeps/didactic_adaptive.yaml",
    "compatibility_small": "sweeps/small/compatibility.yaml",
}
_COMBINED = ["didactic", "svn_ablation", "svn_long", "design_space", "mix_longer", "offline_to_online", "discrete"]

# name -> (stores, one spec per store, output folder)
EXAMPLES: dict[str, tuple[list[str], list[str], str]] = {
    "quick": (["results/quick"], ["sweeps/quick.yaml"], "results/quick/report"),
    **{n: ([f"results/{n}"], [_SPEC.get(n, f"sweeps/small/{n}.yaml")], f"results/{n}/report") for n in _ALONE},
    "report": ([f"results/{n}" for n in _COMBINED], [_SPEC.get(n, f"sweeps/small/{n}.yaml") for n in _COMBINED], "results/report"),
}

# name -> (a published-format file drawn beside the cells, its metric): the README's baseline example
BASELINES = {"design_space_v2": ("results/baselines/behaviour_training.mava.json", "mean_episode_return")}


def present() -> list[str]:
    """The examples whose stores are in this checkout (a study in progress has none until its first runs land)."""
    return [name for name, (stores, _, _) in EXAMPLES.items() if all((ROOT / s / "runs").is_dir() for s in stores)]


def render(name: str, out: str | Path | None = None) -> dict:
    """Render example `name` into `out` (default: its committed folder)."""
    from analysis.report import render_report

    stores, specs, folder = EXAMPLES[name]
    baseline, metric = BASELINES.get(name, (None, None))
    with contextlib.chdir(ROOT):  # the page names its stores as given: relative to the repository
        return render_report(stores, Path(out).absolute() if out else folder, spec=specs, baseline=baseline, baseline_metric=metric)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("names", nargs="*", help=f"default: every one present ({', '.join(EXAMPLES)})")
    names = parser.parse_args(argv).names or present()
    unknown = sorted(set(names) - set(EXAMPLES))
    if unknown:
        parser.error(f"no example {', '.join(unknown)}; they are: {', '.join(EXAMPLES)}")
    for name in tqdm(names, unit="report", desc="re-rendering"):
        result = render(name)
        tqdm.write(f"{name}: {len(result['rendered'])} figures -> {result['index']} ({result['seconds']:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
