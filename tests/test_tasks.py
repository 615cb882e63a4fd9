"""Every task through the command line and the trainer: `recipe env info`, online runs with
evaluation statistics and normalized scores, and clear errors where a task has no dataset."""

import json
import subprocess

import pytest
from pydantic import ValidationError

from recipe.config import RunConfig
from recipe.references import normalized_score
from recipe.train import train
from tests.test_train import _recipe


def test_env_info_reports_per_agent_sizes_and_a_random_return():
    proc = subprocess.run([*_recipe(), "env", "info", "3hopper", "--json"], capture_output=True, text=True, timeout=120, check=True)
    info = json.loads(proc.stdout.strip().splitlines()[-1])
    assert info["obs_dims"] == [8, 9, 8] and info["obs_dim"] == 9
    assert (info["agents"], info["state_dim"], info["action_dim"], info["discrete"], info["episode_limit"]) == (3, 11, 1, False, 1000)
    assert isinstance(info["random_return"], float)


def test_env_info_refuses_an_unknown_task():
    proc = subprocess.run([*_recipe(), "env", "info", "2antt"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "did you mean '2ant'" in proc.stderr


TINY = dict(
    hidden_dim=16,
    hidden_layers=1,
    batch_sequences=4,
    sequence_length=4,
    num_updates=30,
    learning_starts=40,
    log_every=15,
    eval_every=30,
    eval_episodes=2,
    device="cpu",
)


@pytest.mark.parametrize(
    "task, layout",
    [("3hopper", "auto"), ("3hopper", "omiga"), ("simple_spread", "auto"), ("simple_spread", "omar"), ("simple_spread_discrete", "auto")]
    + [("mamujoco:Walker2d:2x3", "auto")],
)
def test_online_runs_on_real_environments_with_evaluation(task, layout, tmp_path, monkeypatch):
    """Only the paper's layouts score against the paper's references: gymnasium-robotics' v5
    bodies and mpe2's negative reward are other environments, so their returns stay unscored."""
    monkeypatch.chdir(tmp_path)  # MuJoCo may write MUJOCO_LOG.TXT into the working directory
    result = train(RunConfig(task=task, layout=layout, mode="online", decomposition="mix", **TINY))
    assert result.status == "ok", result.error
    summary = result.summary()
    for key in ("eval_return_mean", "eval_return_std", "eval_return_min", "eval_return_max"):
        assert summary[key] is not None
    if layout in ("omiga", "omar"):
        assert summary["eval_normalized_mean"] == pytest.approx(normalized_score(task, summary["eval_return_mean"]))
    else:
        assert "eval_normalized_mean" not in summary


def test_normalized_score_uses_the_paper_references():
    assert normalized_score("2ant", 2124.15) == pytest.approx(1.0)
    assert normalized_score("6halfcheetah", -198.76) == pytest.approx(0.0)
    assert normalized_score("simple_spread", (159.8 + 516.8) / 2) == pytest.approx(0.5)
    assert normalized_score("two_step_game", 8.0) is None


def test_offline_mode_without_a_dataset_is_refused_clearly():
    with pytest.raises(ValidationError, match="task .mamujoco:Walker2d:2x3. has no offline dataset yet; give a dataset path") as said:
        RunConfig(task="mamujoco:Walker2d:2x3")
    assert "declare_mamujoco" in str(said.value) and "recipe data record" in str(said.value)  # the way to tiers, not a dead end
    with pytest.raises(ValidationError, match="unknown task"):
        RunConfig(task="4ant")


def test_published_og_marl_names_plan_without_data_and_say_how_to_get_it(tmp_path, monkeypatch):
    monkeypatch.setenv("RECIPE_DATA_DIR", str(tmp_path))
    cfg = RunConfig(task="2ant", dataset="omiga/mamujoco/2ant/Medium-Replay")  # valid with nothing downloaded
    assert cfg.dataset == "omiga/mamujoco/2ant/Medium-Replay"
    with pytest.raises(FileNotFoundError, match="run `recipe data download omiga/mamujoco/2ant`"):
        train(cfg)
    with pytest.raises(ValidationError, match="dataset"):
        RunConfig(task="2ant", dataset="omiga/mamujoco/2ant/medium-replay")  # quality names are case-sensitive
