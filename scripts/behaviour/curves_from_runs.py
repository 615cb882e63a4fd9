"""Behaviour-policy training curves (issue 15) -> results/behaviour/{curves.json, curves.png}:
session 5's DDPG-style runs (/tmp/bp) and session 6's TD3 runs (/tmp/bp3), read from their logs' rows."""

import glob
import json
import re

import pyarrow.parquet as pq
import torch
from matplotlib.figure import Figure

TARGETS = {"2ant": 2000, "3hopper": 2500, "6halfcheetah": 2500}
RUNS = {"td (session 5)": "/tmp/bp", "td3 (session 6)": "/tmp/bp3"}


def rows_of(root, task):
    """Evaluation rows: from the run's checkpoint (rows to its last save) and its progress log (evaluations since)."""
    out = {}
    try:  # a finished run's --out rows: every evaluation
        for r in pq.read_table(f"{root}/{task}/rows.parquet").to_pylist():
            if r.get("eval_return_mean") is not None:
                out[int(r["step"])] = float(r["eval_return_mean"])
    except FileNotFoundError:
        pass
    for ck in glob.glob(f"{root}/{task}/ckpt/*.pt"):
        for r in torch.load(ck, weights_only=True, map_location="cpu")["rows"]:
            if "eval_return_mean" in r:
                out.setdefault(int(r["step"]), float(r["eval_return_mean"]))
    try:
        log = open(f"{root}/{task}/log.txt").read().replace("\r", "\n")
        for step, ret in re.findall(r"(\d+)/\d+ \[[^\]]*ret=([-0-9.e+]+)\]", log):
            if int(step) % 10000 == 0:  # evaluations every 10K; later redraws repeat the last value
                out.setdefault(int(step), float(ret))
    except FileNotFoundError:
        pass
    if not out:  # session 5 kept its curves in curve.json
        try:
            out = {
                int(r["step"]): float(r["eval_return_mean"])
                for r in json.load(open(f"{root}/{task}/curve.json"))
                if "eval_return_mean" in r
            }
        except FileNotFoundError:
            pass
    return dict(sorted(out.items()))


tasks = ("6halfcheetah", "2ant", "3hopper", "simple_spread")
data = {task: {name: rows_of(root, task) for name, root in RUNS.items()} for task in tasks}
json.dump(
    {t: {n: [{"step": s, "eval_return_mean": r} for s, r in rows.items()] for n, rows in d.items() if rows} for t, d in data.items()},
    open("results/behaviour/curves.json", "w"),
    indent=0,
)
fig = Figure(figsize=(16, 3.8), layout="constrained")
for ax, task in zip(fig.subplots(1, 4), tasks, strict=True):
    for (name, rows), colour in zip(data[task].items(), ("#9A9A9A", "#005F86"), strict=True):
        if rows:
            ax.plot([s / 1000 for s in rows], list(rows.values()), marker="o", ms=2.5, color=colour, label=name)
    if task in TARGETS:
        ax.axhline(TARGETS[task], color="#BF5700", ls="--", lw=1, label=f"issue 15's expert target ({TARGETS[task]})")
    ax.set(title=task, xlabel="updates (thousands; 1 env step each)", ylabel="team return (deterministic evaluation)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
fig.suptitle(
    "Online training of the behaviour policies: cen + BRAC alpha=0, 2 x 128, batch 128, 1 CPU thread each"
    " (td: 3 evaluation episodes; td3: 5)"
)
fig.savefig("results/behaviour/curves.png", dpi=100)
print({t: {n: (max(r.values()), max(r)) for n, r in d.items() if r} for t, d in data.items()})
