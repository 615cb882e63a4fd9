"""Datasets the project builds: deterministic rollouts of saved behaviour policies in the real
environment, our on-disk format, `recipe data info`, and the dataset/environment match check."""

import json
import re
import subprocess

import numpy as np
import pytest
import torch

from recipe import tasks as tasks_module
from recipe.config import RunConfig
from recipe.data import build as build_module
from recipe.data import meta as data_meta
from recipe.data.select import select_tiers
from recipe.data.store import load_dataset, load_meta
from recipe.nets import Actor
from recipe.policy import save_policy
from recipe.tasks import get_task
from recipe.train import train
from tests.test_train import _recipe


@pytest.fixture
def policy_root(tmp_path, monkeypatch):
    """Two behaviour policies of simple_spread and a tiers.json, in a private policy folder and cache."""
    root = tmp_path / "policies"
    monkeypatch.setattr(data_meta, "POLICY_ROOT", root)
    monkeypatch.setattr(tasks_module, "_CACHE", {})  # tasks read their tiers when first made: none may leak out
    monkeypatch.setenv("RECIPE_DATA_DIR", str(tmp_path / "cache"))
    spec = get_task("simple_spread").spec
    for i, name in enumerate(("a.pt", "b.pt")):
        torch.manual_seed(i)
        save_policy(
            root / "simple_spread" / name,
            Actor(spec.obs_dim, spec.n_agents, spec.action_dim, False, 16, 1),
            spec,
            "simple_spread",
            16,
            1,
            step=i,
        )
    tiers = {
        "tiers": {
            "expert": {"policies": ["a.pt"], "episodes": 6, "noise": 0.1},
            "medium_replay": {"policies": ["a.pt", "b.pt"], "episodes": 4, "noise": 0.3},
        },
        "combined": {"medium_expert": ["expert", "medium_replay"]},
    }
    (root / "simple_spread" / "tiers.json").write_text(json.dumps(tiers))
    return root


def test_a_built_dataset_is_reproducible_and_described(policy_root):
    make_env = get_task("simple_spread").make_env
    path = build_module.build("simple_spread", "expert", make_env)
    meta = load_meta(path)
    first = meta["checksum"]
    assert build_module.build("simple_spread", "expert", make_env, force=True) == path
    assert load_meta(path)["checksum"] == first  # same command, same checksum
    steps, meta = load_dataset(path)
    assert isinstance(steps["obs"], np.memmap)
    assert steps["obs"].shape == (6 * 25, 3, 18) and meta["episodes"] == 6 and meta["episode_length_mean"] == 25
    assert steps["truncated"].sum() == 6 and not steps["terminated"].any()  # MPE ends by time limit
    assert meta["behaviour"]["policies"][0]["file"] == "a.pt" and meta["environment"]["obs_dims"] == [18, 18, 18]
    team = steps["rewards"].mean(-1).reshape(6, 25).sum(-1)
    assert meta["episode_return_mean"] == pytest.approx(team.mean(), rel=1e-5)
    combined = load_meta(build_module.build("simple_spread", "medium_expert", make_env))
    assert combined["episodes"] == 10


def test_data_info_json_for_a_built_dataset(policy_root):
    path = build_module.build("simple_spread", "expert", get_task("simple_spread").make_env)
    proc = subprocess.run([*_recipe(), "data", "info", str(path), "--json"], capture_output=True, text=True, timeout=120, check=True)
    info = json.loads(proc.stdout.strip().splitlines()[-1])
    assert (info["agents"], info["obs_dim"], info["action_dim"], info["state_dim"], info["discrete"]) == (3, 18, 5, 54, False)
    assert (info["transitions"], info["episodes"]) == (150, 6)
    assert info["episode_return_mean"] == pytest.approx(load_meta(path)["episode_return_mean"])


def test_training_from_a_dataset_path_and_the_match_check(policy_root):
    path = str(build_module.build("simple_spread", "expert", get_task("simple_spread").make_env))
    tiny = dict(
        hidden_dim=16,
        hidden_layers=1,
        batch_sequences=4,
        sequence_length=4,
        num_updates=10,
        log_every=5,
        eval_every=10,
        eval_episodes=1,
        device="cpu",
    )
    result = train(RunConfig(task="simple_spread", dataset=path, **tiny))
    assert result.status == "ok" and result.provenance["dataset_checksum"] == load_meta(path)["checksum"]
    mismatch = r"does not match task '3hopper' in layout 'mamujoco_v1': obs_dim 18 \(dataset\) vs 9 \(environment\); state_dim 54"
    with pytest.raises(ValueError, match=mismatch):
        train(RunConfig(task="3hopper", dataset=path, **tiny))


def test_tier_selection_from_training_snapshots(tmp_path, monkeypatch):
    monkeypatch.setattr(data_meta, "POLICY_ROOT", tmp_path / "policies")
    monkeypatch.setattr(tasks_module, "_CACHE", {})
    snaps = tmp_path / "snaps"
    snaps.mkdir()
    returns = {1000: -50.0, 2000: 10.0, 3000: 45.0, 4000: 100.0, 5000: 60.0}
    for step in [*returns, 1500, 2500]:  # snapshots between evaluations belong to the replay too
        (snaps / f"actor_{step:08d}.pt").write_bytes(b"x")
    training = {"learning_starts": 300, "policy_every": 500, "exploration_noise": 0.2}
    spec = select_tiers("t", snaps, returns, random_return=-20.0, smac_style=False, size=1000, training=training)
    # expert = best (4000); medium = nearest the midpoint of random and expert (40), before the best: 3000
    assert spec["tiers"]["expert"] == {"policies": ["actor_00004000.pt"], "transitions": 1000, "noise": 0.1}
    assert spec["tiers"]["medium"]["policies"] == ["actor_00003000.pt"]
    # medium_replay = the run's own replay up to medium: warm-up random steps, then each snapshot's share
    assert spec["tiers"]["medium_replay"] == {
        "schedule": [["random", 300]] + [[f"actor_{s:08d}.pt", 500] for s in (1000, 1500, 2000, 2500, 3000)],
        "noise": 0.2,
    }
    assert spec["combined"] == {"medium_expert": ["expert", "medium"]} and spec["version"] == 1 and spec["training"] == training
    assert sorted(f.name for f in (tmp_path / "policies" / "t").glob("*.pt")) == [
        f"actor_{s:08d}.pt" for s in (1000, 1500, 2000, 2500, 3000, 4000)
    ]
    again = select_tiers("t", snaps, {**returns, 5000: 200.0}, random_return=-20.0, smac_style=False, size=1000)
    assert again["version"] == 2 and again["tiers"]["expert"]["policies"] == ["actor_00005000.pt"]
    # negative returns (MPE): the midpoint of random (-30) and expert (-10), -20: 2000
    neg = select_tiers("n", snaps, {1000: -40.0, 2000: -25.0, 3000: -10.0}, random_return=-30.0, smac_style=False, size=9)
    assert neg["tiers"]["medium"]["policies"] == ["actor_00002000.pt"]
    # the simple_reference: expert -24, random -25.8; half the expert's return (-12) chose -26.9,
    # worse than random. The midpoint is -24.9: -24.5 is nearest and above random.
    mpe = {1000: -30.0, 2000: -26.9, 3000: -24.5, 4000: -24.0}
    assert select_tiers("m", snaps, mpe, random_return=-25.8, smac_style=False, size=9)["tiers"]["medium"]["policies"] == [
        "actor_00003000.pt"
    ]
    with pytest.raises(ValueError, match=r"select_tiers w: the snapshot nearest the midpoint .* is not above the random policy's return"):
        select_tiers("w", snaps, {1000: -30.0, 2000: -26.9, 4000: -24.0}, random_return=-25.8, smac_style=False, size=9)
    smac = select_tiers("u", snaps, returns, random_return=-20.0, smac_style=True, size=5)
    assert set(smac["tiers"]) == {"good", "medium", "poor", "replay"} and smac["tiers"]["poor"]["policies"] == ["actor_00001000.pt"]


def test_sized_builds_versions_and_replay_schedules(policy_root):
    """A `size` build is the first whole episodes of the full tier; a schedule tier replays its
    policies in order, each for its share; version 2 tiers live apart and record their version."""
    make_env = get_task("simple_spread").make_env
    folder = policy_root / "simple_spread"
    tiers = json.loads((folder / "tiers.json").read_text())
    tiers["version"] = 2
    tiers["tiers"]["expert"] = {"policies": ["a.pt"], "transitions": 500, "noise": 0.1}
    tiers["tiers"]["medium_replay"] = {"schedule": [["random", 100], ["b.pt", 100], ["a.pt", 200]], "noise": 0.3}
    (folder / "tiers.json").write_text(json.dumps(tiers))
    full, meta = load_dataset(build_module.build("simple_spread", "expert", make_env))
    assert meta["transitions"] == 500 and meta["dataset_version"] == 2
    assert data_meta.dataset_path("simple_spread", "expert").parts[-2:] == ("v2", "expert")
    small_path = build_module.build("simple_spread", "expert", make_env, size=120)
    small, small_meta = load_dataset(small_path)
    assert small_path.name == "expert@120" and small_meta["transitions"] == 125 and small_meta["size"] == 120  # whole episodes
    assert np.array_equal(small["actions"], full["actions"][:125]) and np.array_equal(small["obs"], full["obs"][:125])
    replay, replay_meta = load_dataset(build_module.build("simple_spread", "medium_replay", make_env))
    assert replay_meta["transitions"] == 400 and replay_meta["episodes"] == 16
    first = replay["actions"][:100]  # the random warm-up: uniform in [-1, 1], no policy
    assert first.min() < -0.9 and first.max() > 0.9
    assert [p["file"] for p in replay_meta["behaviour"]["policies"]] == ["random", "b.pt", "a.pt"]
    half, _ = load_dataset(build_module.build("simple_spread", "medium_replay", make_env, size=200))
    assert len(half["rewards"]) == 200  # each share halved: 50 + 50 + 100
    assert data_meta.reference_key("simple_spread") == "simple_spread@recipe-v2"
    assert data_meta.version_of("simple_spread", meta["checksum"]) == ""
    tiers["checksums"], tiers["previous"] = {"expert": meta["checksum"]}, {"1": {"expert": "abc"}}
    (folder / "tiers.json").write_text(json.dumps(tiers))
    assert data_meta.version_of("simple_spread", meta["checksum"]) == "2" and data_meta.version_of("simple_spread", "abc") == "1"
    tiers["reference"] = {"min": -100.0, "max": -1.0}
    (folder / "tiers.json").write_text(json.dumps(tiers))
    assert build_module.reference("simple_spread", make_env) == (-100.0, -1.0)  # recorded: no tier is built to score a run


def test_data_list_shows_built_tiers_and_published_datasets():
    proc = subprocess.run([*_recipe(), "data", "list"], capture_output=True, text=True, timeout=120, check=True)
    lines = proc.stdout.splitlines()
    ant = next(line for line in lines if line.split() and line.split()[0] == "2ant")
    assert {"expert", "medium", "medium_replay", "medium_expert"} <= {q.rstrip("*") for q in ant.split()[1:]}
    smax = next(line for line in lines if line.split() and line.split()[0] == "3m")
    assert {"good", "medium", "poor", "replay"} <= {q.rstrip("*") for q in smax.split()[1:]}
    assert any(line.split() and line.split()[0] == "omiga/mamujoco/2ant" and "Medium-Replay" in line for line in lines)


def test_record_writes_checksums_and_reference_and_builds_are_checked_against_them(policy_root):
    make_env = get_task("simple_spread").make_env
    spec = build_module.record("simple_spread", make_env)
    on_disk = json.loads((policy_root / "simple_spread" / "tiers.json").read_text())
    assert on_disk["checksums"] == spec["checksums"] and set(spec["checksums"]) == {"expert", "medium_replay", "medium_expert"}
    expert = load_meta(build_module.build("simple_spread", "expert", make_env))
    replay = load_meta(build_module.build("simple_spread", "medium_replay", make_env))
    assert (spec["reference"]["min"], spec["reference"]["max"]) == (replay["episode_return_min"], expert["episode_return_max"])
    assert spec["checksums"]["expert"] == expert["checksum"]
    on_disk["checksums"]["expert"] = "0" * 64
    (policy_root / "simple_spread" / "tiers.json").write_text(json.dumps(on_disk))
    with pytest.warns(UserWarning, match="simple_spread/expert: checksum .* differs from the recorded 000000000000"):
        build_module.build("simple_spread", "expert", make_env, force=True)


@pytest.mark.parametrize(
    "field, damage, said",
    [
        ("rewards", lambda a: a.__setitem__((3, 0), np.nan), "'rewards' has 1 non-finite"),
        ("obs", lambda a: a.__setitem__((5, 1, 0), np.inf), "'obs' has 1 non-finite"),
        ("actions", lambda a: a.__imul__(50), "outside [-1, 1]"),
    ],
    ids=["nan-reward", "inf-observation", "actions-x50"],
)
def test_non_finite_or_out_of_range_data_is_refused_naming_the_field(tmp_path, field, damage, said, capsys):
    # Fault 6 of issue 41: these trained to 'diverged' (or, actions x50, 'ok') results, and `data check`
    # passed NaN rewards. Refused where data is read, in one line naming the field.
    from recipe.cli import main
    from recipe.data.offline import OfflineData
    from recipe.data.steps import steps_checksums
    from recipe.data.store import save_dataset
    from recipe.envs.two_step import SPEC
    from tests.conftest import random_data

    data = random_data(SPEC)
    steps = {
        "obs": data.obs.numpy().copy(), "state": data.state.numpy().copy(), "actions": data.actions.numpy().copy(),
        "legal": data.legal.numpy().copy(), "rewards": data.rewards.numpy().copy(),
        "terminated": data.terminated.numpy().astype(bool), "truncated": np.zeros(len(data.obs), bool),
    }  # fmt: skip
    folder = tmp_path / "bad"
    save_dataset(folder, steps, {"task": "two_step_game"})
    damage(steps[field])
    with pytest.raises(ValueError, match=re.escape(said)):
        OfflineData.from_steps(steps)
    # the same data in a folder written before this check (its checksums those of the damaged arrays)
    np.save(folder / f"{field}.npy", steps[field])
    meta = json.loads((folder / "meta.json").read_text())
    meta["checksum"], meta["field_checksums"] = steps_checksums(steps)
    (folder / "meta.json").write_text(json.dumps(meta))
    assert main(["data", "check", str(folder), "--task", "two_step_game"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and said in err[0]


def test_a_meta_json_of_nothing_and_negative_didactic_seeds_get_one_line(tmp_path, capsys):
    # Fault 11 of issue 41: a dataset meta.json of {} (KeyError) and `didactic --seeds -3` (a ValueError
    # from the packer) were tracebacks.
    from recipe.cli import main

    folder = tmp_path / "empty"
    folder.mkdir()
    (folder / "meta.json").write_text("{}")
    assert main(["data", "info", str(folder)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "meta.json lacks shapes, checksum" in err[0]
    with pytest.raises(SystemExit) as refused:
        main(["didactic", "--seeds", "-3"])
    assert refused.value.code == 2 and "--seeds: give an integer >= 1 (got -3)" in capsys.readouterr().err
