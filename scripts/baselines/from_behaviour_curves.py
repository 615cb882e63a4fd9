"""results/behaviour/curves.json (the online trainings that made the built tiers' behaviour policies)
-> behaviour_training.mava.json, in the layout Mava's JsonLogger writes (marl_eval.json_tools.JsonLogger):
environment -> task -> algorithm -> seed_<s> -> step_<k> {step_count, mean_episode_return: [v]} and
absolute_metrics. Ours, not Mava's numbers: step_count is updates (Mava's: environment steps), there is
no elapsed_time or steps_per_second (not recorded), and absolute_metrics holds the best evaluation during
training (Mava's: the best policy evaluated again over 10x the episodes). Run from the repository root."""

import json
from pathlib import Path

ALGORITHMS = {"td (session 5)": "online cen+td", "td3 (session 6)": "online cen+td3"}

curves = json.loads(Path("results/behaviour/curves.json").read_text())
data: dict = {"mamujoco": {}}
for task, runs in curves.items():
    for name, rows in runs.items():
        run = {"absolute_metrics": {"mean_episode_return": [max(r["eval_return_mean"] for r in rows)]}}
        for k, r in enumerate(rows):
            run[f"step_{k}"] = {"step_count": r["step"], "mean_episode_return": [r["eval_return_mean"]]}
        data["mamujoco"].setdefault(task, {})[ALGORITHMS[name]] = {"seed_0": run}  # recipe train's default seed
Path("results/baselines/behaviour_training.mava.json").write_text(json.dumps(data, indent=4) + "\n")
