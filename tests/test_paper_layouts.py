"""The paper's data in the layouts it was recorded in. Vaults are written with the project's own
writer (recipe.data.vault.write_vault) from real rollouts of the OMIGA layout (gymnasium v4
bodies) and the OMAR layout (mpe2's world), the way OG-MARL publishes them: OMIGA's with one
final-observation row per episode carrying the terminal flag, OMAR's with a terminal on every
25th step; truncations all zero. Then: ends read as truncations, `recipe data info` and
`recipe data check` on them, and a reduced copy of sweeps/figure_main.yaml trained, evaluated,
scored and drawn on them."""

from __future__ import annotations

import json
import math
import subprocess
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import yaml

from recipe.data.vault import write_vault
from recipe.envs.omar import OmarSpread
from recipe.envs.omiga import OmigaMuJoCo
from tests.test_train import _recipe

ROOT = Path(__file__).resolve().parents[1]
# task -> (action noise std, or None for uniform random actions; episodes)
ROLLOUTS = {"2ant": (0.1, 2), "3hopper": (None, 4), "6halfcheetah": (None, 2)}


def _episodes(env, episodes: int, noise: float | None, seed: int) -> list[dict]:
    rng = np.random.default_rng(seed)
    out = []
    for e in range(episodes):
        ts = env.reset(seed=seed * 1000 + e)
        obs, states, actions, rewards = [ts.obs], [ts.state], [], []
        while not ts.last:
            shape = (env.spec.n_agents, env.spec.action_dim)
            a = rng.uniform(-1, 1, shape) if noise is None else np.clip(rng.normal(0, noise, shape), -1, 1)
            ts = env.step(a.astype(np.float32))
            obs.append(ts.obs), states.append(ts.state), actions.append(a), rewards.append(ts.rewards)
        out.append({"obs": obs, "state": states, "actions": actions, "rewards": rewards, "terminated": ts.terminated})
    return out


def omiga_leaves(episodes: list[dict], id_first: bool = False, actions_swapped: bool = False) -> dict[str, np.ndarray]:
    """OMIGA's recording as OG-MARL's vaults hold it: every step, then the final observation on a
    row of its own carrying the terminal flag (a time-limit end too), truncations zero."""
    obs, state, actions, rewards, terminals = [], [], [], [], []
    for ep in episodes:
        steps = len(ep["actions"])
        obs += ep["obs"]
        state += ep["state"]
        actions += ep["actions"] + [np.zeros_like(ep["actions"][0])]
        rewards += ep["rewards"] + [np.zeros_like(ep["rewards"][0])]
        terminals += [0.0] * steps + [1.0]
    obs, actions = np.array(obs, np.float32), np.array(actions, np.float32)
    n = obs.shape[1]
    if id_first:  # another layout of the same numbers: the one-hot id before the features
        obs = np.concatenate([obs[..., -n:], obs[..., :-n]], -1)
    if actions_swapped:  # gymnasium-robotics' 2ant order: the agents' actuators traded
        actions = actions[:, ::-1]
    t = len(terminals)
    return {
        "observations": obs[None],
        "actions": actions[None],
        "rewards": np.array(rewards, np.float32)[None],
        "terminals": np.repeat(np.array(terminals, np.float32)[None, :, None], n, -1),
        "truncations": np.zeros((1, t, n), np.float32),
        "infos.state": np.array(state, np.float32)[None],
    }


def omar_leaves(rows: list[list[dict]]) -> dict[str, np.ndarray]:
    """OMAR's recording as OG-MARL's vaults hold it: B rows of 25-step episodes, a terminal on the
    last step of each, truncations zero; the state is the observations concatenated."""
    leaves: dict[str, list] = {k: [] for k in ("observations", "actions", "rewards", "terminals", "infos.state")}
    for episodes in rows:
        obs, state, actions, rewards, terminals = [], [], [], [], []
        for ep in episodes:
            steps = len(ep["actions"])
            obs += ep["obs"][:-1]
            state += ep["state"][:-1]
            actions += ep["actions"]
            rewards += ep["rewards"]
            terminals += [0.0] * (steps - 1) + [1.0]
        for key, value in zip(leaves, (obs, actions, rewards, terminals, state), strict=True):
            leaves[key].append(np.array(value, np.float32))
    out = {k: np.stack(v) for k, v in leaves.items()}
    n = out["observations"].shape[2]
    out["terminals"] = np.repeat(out["terminals"][..., None], n, -1)
    out["truncations"] = np.zeros_like(out["terminals"])
    return out


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory) -> Path:
    """$RECIPE_DATA_DIR with vaults where the published names resolve: og-marl/omiga/mamujoco/<task>.vlt/Expert
    and og-marl/omar/mpe/simple_spread.vlt/Expert."""
    root = tmp_path_factory.mktemp("data")
    for task, (noise, episodes) in ROLLOUTS.items():
        env = OmigaMuJoCo(task)
        write_vault(root / "og-marl/omiga/mamujoco" / f"{task}.vlt" / "Expert", omiga_leaves(_episodes(env, episodes, noise, seed=1)))
        env.close()
    env = OmarSpread()
    write_vault(root / "og-marl/omar/mpe/simple_spread.vlt/Expert", omar_leaves([_episodes(env, 6, None, seed=s) for s in (1, 2)]))
    env.close()
    return root


def _run(*args: str, env: dict | None = None, cwd: Path | None = None) -> subprocess.CompletedProcess:
    import os

    return subprocess.run([*_recipe(), *args], capture_output=True, text=True, timeout=900, env={**os.environ, **(env or {})}, cwd=cwd)


def test_time_limit_ends_are_read_as_truncations(data_dir):
    """6halfcheetah never terminates: both episodes end at the limit. 3hopper falls: every end is a termination."""
    expected = {"6halfcheetah": (2, 0, 2), "3hopper": (4, 4, 0), "2ant": (2, 0, 2)}  # episodes, terminated, truncated
    for task, (episodes, terminated, truncated) in expected.items():
        proc = _run("data", "info", str(data_dir / "og-marl/omiga/mamujoco" / f"{task}.vlt/Expert"), "--json")
        assert proc.returncode == 0, proc.stderr
        info = json.loads(proc.stdout.strip().splitlines()[-1])
        got = (info["episodes"], info["terminated_episodes"], info["truncated_episodes"])
        assert got == (episodes, terminated, truncated), (task, info)
        assert info["layout"] == "omiga" and "paper" in info["scored"]
        rule = info["time_limit_rule"]
        assert rule["applied"] and rule["final_observation_rows_dropped"] == episodes
        if truncated:
            assert info["episode_length_mean"] == 1000 and rule["decided_by"] == "episode lengths"
    proc = _run("data", "info", str(data_dir / "og-marl/omar/mpe/simple_spread.vlt/Expert"), "--json")
    info = json.loads(proc.stdout.strip().splitlines()[-1])
    assert (info["episodes"], info["terminated_episodes"], info["truncated_episodes"]) == (12, 0, 12)
    assert info["layout"] == "omar" and info["episode_length_mean"] == 25 and not info["time_limit_rule"]["final_observation_rows"]


def test_a_read_vault_bootstraps_at_time_limits_and_not_at_falls(data_dir):
    from recipe.tasks import get_task

    cheetah = get_task("6halfcheetah").resolve("auto", "omiga/mamujoco/6halfcheetah/Expert")
    assert cheetah.current.name == "omiga"
    import os

    os.environ["RECIPE_DATA_DIR"] = str(data_dir)
    try:
        data = cheetah.dataset("omiga/mamujoco/6halfcheetah/Expert")
        hopper = get_task("3hopper", "omiga").dataset("omiga/mamujoco/3hopper/Expert")
    finally:
        del os.environ["RECIPE_DATA_DIR"]
    assert len(data.obs) == 2000 and data.terminated.sum() == 0  # 2 x 1000 steps, the final rows dropped
    assert len(data.sample_positions) == 1998  # the last step of a time-limit episode has no stored next observation
    ends = np.flatnonzero(hopper.terminated.numpy())
    assert len(ends) == 4 and (hopper.next_index[ends] == ends).all()  # a fall: done, no bootstrap


def test_data_check_passes_on_matching_data_and_names_the_difference_otherwise(data_dir, tmp_path):
    ant = data_dir / "og-marl/omiga/mamujoco/2ant.vlt/Expert"
    proc = _run("data", "check", str(ant), "--json")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    table = json.loads(proc.stdout.strip().splitlines()[-1])
    assert table["ok"] and table["layout"] == "omiga"
    statuses = {r["check"]: r["status"] for r in table["checks"]}
    assert statuses["rewards recomputed"] == "pass" and statuses["signature: 84 contact-force dims zero"] == "pass"
    assert all(s in ("pass", "skip") for s in statuses.values())

    episodes = _episodes(OmigaMuJoCo("2ant"), 1, 0.3, seed=5)
    swapped = write_vault(tmp_path / "omiga/mamujoco/2ant.vlt/Swapped", omiga_leaves(episodes, actions_swapped=True))
    proc = _run("data", "check", str(swapped))
    assert proc.returncode == 1 and "FAIL  rewards recomputed" in proc.stdout, proc.stdout

    id_first = write_vault(tmp_path / "omiga/mamujoco/2ant.vlt/IdFirst", omiga_leaves(episodes, id_first=True))
    proc = _run("data", "check", str(id_first), "--layout", "omiga")
    assert proc.returncode == 1 and "FAIL  signature: one-hot id after the features" in proc.stdout, proc.stdout

    hopper = data_dir / "og-marl/omiga/mamujoco/3hopper.vlt/Expert"
    proc = _run("data", "check", str(hopper), "--task", "2ant")
    assert proc.returncode == 1 and "obs_dim 14 (dataset) vs 113 (environment)" in proc.stdout, proc.stdout

    proc = _run("data", "check", str(data_dir / "og-marl/omar/mpe/simple_spread.vlt/Expert"))
    assert proc.returncode == 0 and "layout 'omar'" in proc.stdout, proc.stdout


def test_a_mismatched_dataset_is_one_clear_line(data_dir):
    proc = _run("train", "task=2ant", "layout=mamujoco_v1", "dataset=omiga/mamujoco/2ant/Expert", env={"RECIPE_DATA_DIR": str(data_dir)})
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    (line,) = proc.stderr.strip().splitlines()
    assert "obs_dim 113 (dataset) vs 63 (environment)" in line and "omiga (agents 2, obs_dim 113" in line and "layout=NAME" in line


def test_reduced_figure_main_trains_evaluates_scores_and_draws(data_dir, tmp_path):
    """The committed spec with small networks and budgets, one design cell and one dataset per task."""
    spec = yaml.safe_load((ROOT / "sweeps/figure_main.yaml").read_text())
    spec["name"] = "figure_main_small"
    spec["fixed"].update(
        num_updates=20, eval_every=20, log_every=10, eval_episodes=1, compile=False, hidden_dim=32, hidden_layers=1, batch_sequences=4
    )
    spec["fixed"]["sequence_length"] = 5
    spec["grid"] = {"decomposition": ["mix"], "value_learning": ["td"], "extraction": ["brac"], "alpha": [1.0]}
    spec["zip"] = [[entry for entry in spec["zip"][0] if entry["dataset"].endswith("/Expert")]]
    spec["seeds"] = 1
    path = tmp_path / "figure_main_small.yaml"
    path.write_text(yaml.safe_dump(spec))
    results = tmp_path / "results"
    env = {"RECIPE_DATA_DIR": str(data_dir)}
    proc = _run("sweep", "run", str(path), "--results", str(results), "--executor", "serial", "--no-progress", env=env, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    runs = pq.read_table(results / "runs").to_pandas()
    assert sorted(runs["task"]) == ["2ant", "3hopper", "6halfcheetah", "simple_spread"]
    for row in runs.itertuples():
        assert row.status == "ok", row.error
        assert math.isfinite(row.eval_normalized_mean), row
        assert row.env_layout == {"simple_spread": "omar"}.get(row.task, "omiga")
        assert row.score_reference == row.task  # the paper's references
    proc = _run("report", str(results), "--spec", str(path), env=env, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    assert "main" in summary["rendered"]
    assert (results / "report" / "main.png").is_file()
