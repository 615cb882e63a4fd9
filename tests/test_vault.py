"""recipe.data.vault on fixture Vaults written with tensorstore alone, in flashbax's on-disk layout:
metadata.json (version, structure_shape, structure_dtype), one OCDBT store in the quality folder,
each leaf a zarr v2 array '<dotted.path>.' of shape (B, 10**13, ...), gzip level 5, chunked along
T, and an int32 'vault_index' of shape [1]. Every fixture also writes steps past vault_index,
which must not be read."""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
import tensorstore  # noqa: E402,F401  (in the test extra: a missing install must fail, not skip)
import torch

from recipe.data.offline import OfflineData  # noqa: E402
from recipe.data.vault import episode_stats, list_qualities, read_vault, vault_info  # noqa: E402
from recipe.data.vault import write_vault as recipe_write_vault  # noqa: E402

EXTRA = 3  # steps written past vault_index


def write_vault(
    quality: Path,
    leaves: dict[str, np.ndarray],
    length: int,
    version: float = 1.2,
    chunk_t: int | None = None,
    skip_store: tuple[str, ...] = (),
) -> Path:
    """The project's writer (recipe.data.vault.write_vault); `skip_store` leaves are listed in
    metadata.json but absent from the store, as a damaged Vault's would be."""
    stored = {k: v for k, v in leaves.items() if k not in skip_store}
    path = recipe_write_vault(quality, stored, length, version=version, chunk_t=chunk_t, env="fixture")
    if skip_store:
        meta = json.loads((path / "metadata.json").read_text())
        for key in skip_store:
            *parents, last = key.split(".")
            node = meta["structure_shape"]
            for p in parents:
                node = node.setdefault(p, {})
            node[last] = str(leaves[key].shape)
        (path / "metadata.json").write_text(json.dumps(meta))
    return path


class Recorder:
    """Builds rows of episodes. obs[..., 0] is a unique episode id and obs[..., 1] the step in it."""

    def __init__(self, n: int, obs_dim: int, seed: int):
        self.n, self.obs_dim = n, obs_dim
        self.rng = np.random.default_rng(seed)
        self.next_id = 0
        self.episodes: list[dict] = []  # in read order: return, length, ended, end kind

    def row(self, plan: list[tuple[int, str | None]], extra: int = EXTRA) -> dict[str, np.ndarray]:
        """plan: (length, end) with end 'terminal', 'terminal_one' (agent 1 only), 'truncation', None."""
        n, parts = self.n, []
        for length, end in plan:
            obs = self.rng.standard_normal((length, n, self.obs_dim)).astype(np.float32)
            obs[..., 0] = self.next_id
            obs[..., 1] = np.arange(length)[:, None]
            rewards = self.rng.standard_normal((length, n)).astype(np.float32)
            terminals = np.zeros((length, n), np.float32)
            truncations = np.zeros((length, n), np.float32)
            if end == "terminal":
                terminals[-1] = 1
            elif end == "terminal_one":
                terminals[-1, 1] = 1
            elif end == "truncation":
                truncations[-1] = 1
            parts.append({"observations": obs, "rewards": rewards, "terminals": terminals, "truncations": truncations})
            self.episodes.append(
                {
                    "id": self.next_id,
                    "return": float(rewards.astype(np.float64).sum(0).mean()),
                    "length": length,
                    "ended": end is not None,
                    "end": end,
                }
            )
            self.next_id += 1
        garbage = {  # past vault_index: nonzero, with flags, never to be read
            "observations": np.full((extra, n, self.obs_dim), 99, np.float32),
            "rewards": np.full((extra, n), 1e6, np.float32),
            "terminals": np.ones((extra, n), np.float32),
            "truncations": np.zeros((extra, n), np.float32),
        }
        parts.append(garbage)
        return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def stack(rows: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    return {k: np.stack([r[k] for r in rows]) for k in rows[0]}


# --- fixtures ---------------------------------------------------------------------------------

MAMUJOCO_PLAN = [(5, "terminal"), (7, "truncation"), (4, "terminal_one"), (6, "terminal")]
SMAC_PLAN = [(6, "terminal"), (9, "terminal"), (4, "terminal")]
OMAR_PLANS = [
    [(6, "terminal"), (8, "truncation"), (6, None)],
    [(5, "truncation"), (5, "terminal"), (10, None)],
    [(9, "terminal"), (7, "terminal"), (4, None)],
    [(3, "terminal"), (12, "truncation"), (5, None)],
    [(10, "terminal"), (9, "terminal"), (1, None)],
]


@pytest.fixture(scope="module")
def mamujoco(tmp_path_factory):
    """Continuous, B = 1, 3 agents, infos.state, flashbax's default (tensorstore-chosen) chunks."""
    rec = Recorder(n=3, obs_dim=14, seed=1)
    leaves = stack([rec.row(MAMUJOCO_PLAN)])
    t = sum(length for length, _ in MAMUJOCO_PLAN)
    leaves["actions"] = rec.rng.uniform(-1, 1, (1, t + EXTRA, 3, 1)).astype(np.float32)
    leaves["infos.state"] = rec.rng.standard_normal((1, t + EXTRA, 11)).astype(np.float32)
    path = write_vault(tmp_path_factory.mktemp("v") / "mamujoco" / "3hopper.vlt" / "Medium-Replay", leaves, t, version=1.2)
    return path, leaves, rec, t


@pytest.fixture(scope="module")
def smac(tmp_path_factory):
    """Discrete, int actions with legal masks, version 1.1, small chunks so reads span several."""
    rec = Recorder(n=3, obs_dim=30, seed=2)
    leaves = stack([rec.row(SMAC_PLAN)])
    t = sum(length for length, _ in SMAC_PLAN)
    legal = rec.rng.random((1, t + EXTRA, 3, 9)) < 0.5
    legal[..., 0] = True
    actions = np.array([[[rec.rng.choice(np.flatnonzero(legal[0, s, i])) for i in range(3)] for s in range(t + EXTRA)]], np.int32)
    leaves["actions"] = actions
    leaves["infos.legals"] = legal.astype(np.float32)
    leaves["infos.state"] = rec.rng.standard_normal((1, t + EXTRA, 48)).astype(np.float32)
    path = write_vault(tmp_path_factory.mktemp("v") / "smac_v1" / "3m.vlt" / "Good", leaves, t, version=1.1, chunk_t=4)
    return path, leaves, rec, t


@pytest.fixture(scope="module")
def omar(tmp_path_factory):
    """B = 5 rows of 20 steps, each ending in an unfinished episode; no infos.state."""
    rec = Recorder(n=3, obs_dim=18, seed=3)
    leaves = stack([rec.row(plan) for plan in OMAR_PLANS])
    leaves["actions"] = rec.rng.uniform(-1, 1, (5, 20 + EXTRA, 3, 2)).astype(np.float32)
    path = write_vault(tmp_path_factory.mktemp("v") / "omar" / "mpe" / "simple_spread.vlt" / "Medium", leaves, 20, chunk_t=8)
    return path, leaves, rec, 20


def valid(leaves: dict[str, np.ndarray], key: str, t: int) -> np.ndarray:
    array = leaves[key][:, :t]
    return array.reshape(-1, *array.shape[2:])


def check_episodes(steps: dict, meta: dict, rec: Recorder) -> None:
    returns, lengths, ended = episode_stats(steps["rewards"], steps["terminated"], steps["truncated"])
    assert len(returns) == len(rec.episodes) == meta["episodes"]
    np.testing.assert_allclose(returns, [e["return"] for e in rec.episodes], rtol=1e-6, atol=1e-6)
    np.testing.assert_array_equal(lengths, [e["length"] for e in rec.episodes])
    assert ended.all()  # every row's last step ends an episode
    ends = np.flatnonzero(steps["terminated"] | steps["truncated"])
    for e, end in zip(rec.episodes, ends, strict=True):
        assert steps["obs"][end, 0, 0] == e["id"]
        if e["end"] in ("terminal", "terminal_one"):
            assert steps["terminated"][end] and not steps["truncated"][end]
        else:  # a truncation, or an unfinished episode cut by the end of its row
            assert steps["truncated"][end] and not steps["terminated"][end]
    finished = [e for e in rec.episodes if e["ended"]]
    assert meta["unfinished_episodes"] == len(rec.episodes) - len(finished)
    assert meta["episode_return_mean"] == pytest.approx(np.mean([e["return"] for e in finished]), rel=1e-6)
    assert meta["episode_return_min"] == pytest.approx(min(e["return"] for e in finished), rel=1e-6)
    assert meta["episode_return_max"] == pytest.approx(max(e["return"] for e in finished), rel=1e-6)
    assert meta["episode_length_mean"] == pytest.approx(np.mean([e["length"] for e in finished]))


def check_sampling(steps: dict, meta: dict) -> None:
    """No sampleable transition crosses an episode (or row) boundary; truncated steps are never sampled."""
    data = OfflineData.from_steps(steps, meta)
    pos = data.sample_positions.numpy()
    nxt = data.next_index.numpy()[pos]
    episode, step = steps["obs"][:, 0, 0], steps["obs"][:, 0, 1]
    assert not steps["truncated"][pos].any()
    assert (episode[nxt] == episode[pos]).all()
    term = steps["terminated"][pos]
    assert (nxt[term] == pos[term]).all()
    assert (step[nxt[~term]] == step[pos[~term]] + 1).all()
    batch = data.sample(64, 5, torch.Generator().manual_seed(0))
    same = batch.next_obs[:, 0, 0] == batch.obs[:, 0, 0]
    assert same.all()
    advanced = batch.next_obs[:, 0, 1] == batch.obs[:, 0, 1] + 1
    assert (advanced | (batch.done == 1)).all()


# --- reading ---------------------------------------------------------------------------------


def test_continuous_vault(mamujoco):
    path, leaves, rec, t = mamujoco
    steps, meta = read_vault(path)
    assert steps["obs"].shape == (t, 3, 14) and steps["obs"].dtype == np.float32
    assert steps["state"].shape == (t, 11) and steps["actions"].shape == (t, 3, 1) and steps["legal"].shape == (t, 3, 1)
    assert steps["rewards"].shape == (t, 3) and steps["terminated"].dtype == bool and steps["truncated"].dtype == bool
    np.testing.assert_array_equal(steps["obs"], valid(leaves, "observations", t))
    np.testing.assert_array_equal(steps["state"], valid(leaves, "infos.state", t))
    np.testing.assert_array_equal(steps["actions"], valid(leaves, "actions", t))
    assert steps["legal"].all()
    check_episodes(steps, meta, rec)
    assert meta["episodes"] == 4 and meta["unfinished_episodes"] == 0 and meta["mixed_end_steps"] == 1  # agent 1 alone
    assert meta["scenario"] == "3hopper" and meta["quality"] == "Medium-Replay" and meta["vault_version"] == 1.2
    assert meta["batch_rows"] == 1 and meta["transitions"] == t and meta["source"] == str(path)
    assert not meta["discrete"] and meta["state_source"] == "infos.state"
    json.dumps(meta)  # plain values only
    check_sampling(steps, meta)


def test_discrete_vault(smac):
    path, leaves, rec, t = smac
    steps, meta = read_vault(path)
    actions = valid(leaves, "actions", t)
    np.testing.assert_array_equal(steps["actions"], np.eye(9, dtype=np.float32)[actions])
    np.testing.assert_array_equal(steps["legal"], valid(leaves, "infos.legals", t) != 0)
    assert steps["legal"].dtype == bool and steps["actions"].shape == (t, 3, 9)
    np.testing.assert_array_equal(steps["state"], valid(leaves, "infos.state", t))
    check_episodes(steps, meta, rec)
    assert meta["episodes"] == 3 and meta["terminated_episodes"] == 3 and not steps["truncated"].any()
    assert meta["discrete"] and meta["vault_version"] == 1.1 and meta["legal_repaired"] == 0
    check_sampling(steps, meta)


def test_rows_end_to_end(omar):
    path, leaves, rec, t = omar
    steps, meta = read_vault(path)
    assert steps["obs"].shape == (5 * t, 3, 18)
    np.testing.assert_array_equal(steps["obs"], valid(leaves, "observations", t))  # row 0, then row 1, ...
    row_ends = np.arange(1, 6) * t - 1
    assert steps["truncated"][row_ends].all() and not steps["terminated"][row_ends].any()
    np.testing.assert_array_equal(steps["state"], steps["obs"].reshape(5 * t, 54))  # fallback: observations concatenated
    assert meta["state_source"].startswith("observations")
    check_episodes(steps, meta, rec)
    assert meta["batch_rows"] == 5 and meta["episodes"] == 15 and meta["unfinished_episodes"] == 5
    check_sampling(steps, meta)


def test_vault_info(mamujoco, smac, omar):
    expected = {
        id(mamujoco): dict(agents=3, obs_dim=14, action_dim=1, state_dim=11, discrete=False, transitions=22, episodes=4),
        id(smac): dict(agents=3, obs_dim=30, action_dim=9, state_dim=48, discrete=True, transitions=19, episodes=3),
        id(omar): dict(agents=3, obs_dim=18, action_dim=2, state_dim=54, discrete=False, transitions=100, episodes=15),
    }
    for fixture in (mamujoco, smac, omar):
        info = vault_info(fixture[0])
        assert {k: info[k] for k in expected[id(fixture)]} == expected[id(fixture)]
        meta = read_vault(fixture[0])[1]
        assert info["episode_return_mean"] == pytest.approx(meta["episode_return_mean"])
        assert info["episode_length_mean"] == pytest.approx(meta["episode_length_mean"])


def test_list_qualities(mamujoco, tmp_path):
    vlt = mamujoco[0].parent
    (vlt / "Expert").mkdir()
    try:
        assert list_qualities(vlt) == ["Medium-Replay"]  # a folder without metadata.json is not a quality
        (vlt / "Expert" / "metadata.json").write_text("{}")
        assert list_qualities(vlt) == ["Expert", "Medium-Replay"]
    finally:
        shutil.rmtree(vlt / "Expert")
    with pytest.raises(ValueError, match="'.vlt'"):
        list_qualities(tmp_path)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        list_qualities(tmp_path / "nope.vlt")


def test_padding_steps_are_dropped(tmp_path):
    """A per-step infos.mask (tfrecord conversions' zero padding) removes the steps it marks 0."""
    rec = Recorder(n=2, obs_dim=4, seed=4)
    leaves = stack([rec.row([(3, "terminal"), (4, "terminal")], extra=0), rec.row([(5, "terminal"), (2, "terminal")], extra=0)])
    mask = np.ones((2, 7), np.float32)
    leaves = {k: np.concatenate([v, np.ones_like(v[:, :2])], axis=1) for k, v in leaves.items()}  # 2 padded steps per row
    mask = np.concatenate([mask, np.zeros((2, 2), np.float32)], axis=1)
    leaves["infos.mask"] = mask
    leaves["actions"] = np.zeros((2, 9, 2), np.int32)
    leaves["infos.legals"] = np.ones((2, 9, 2, 3), np.float32)
    steps, meta = read_vault(write_vault(tmp_path / "p.vlt" / "Good", leaves, 9))
    assert meta["padding_steps_dropped"] == 4 and len(steps["obs"]) == 14
    check_episodes(steps, meta, rec)


def test_illegal_recorded_action_is_made_legal(tmp_path):
    rec = Recorder(n=2, obs_dim=4, seed=5)
    leaves = stack([rec.row([(4, "terminal")], extra=0)])
    leaves["actions"] = np.full((1, 4, 2), 2, np.int32)
    legals = np.ones((1, 4, 2, 3), np.float32)
    legals[0, 1, 0, 2] = 0
    leaves["infos.legals"] = legals
    with pytest.warns(UserWarning, match="legal mask forbids"):
        steps, meta = read_vault(write_vault(tmp_path / "i.vlt" / "Good", leaves, 4))
    assert meta["legal_repaired"] == 1 and steps["legal"][1, 0].tolist() == [True, True, True]
    OfflineData.from_steps(steps, meta)


# --- errors ------------------------------------------------------------------------------------


def test_path_not_inside_a_vault(tmp_path):
    plain = tmp_path / "plain" / "Good"
    plain.mkdir(parents=True)
    with pytest.raises(ValueError, match="not inside a Vault folder") as err:
        read_vault(plain)
    assert str(plain) in str(err.value)
    (tmp_path / "plain" / "3m.vlt").mkdir()
    with pytest.raises(ValueError, match="Vaults found in it: 3m.vlt"):
        read_vault(tmp_path / "plain")
    deep = tmp_path / "x.vlt" / "Good" / "d"
    deep.mkdir(parents=True)
    with pytest.raises(ValueError, match="not a quality folder") as err:
        read_vault(deep)
    assert str(deep) in str(err.value)


def test_vault_without_quality(mamujoco):
    vlt = mamujoco[0].parent
    with pytest.raises(ValueError, match="give one of its qualities") as err:
        vault_info(vlt)
    assert str(vlt) in str(err.value) and "Medium-Replay" in str(err.value)


def test_missing_quality(mamujoco, tmp_path):
    vlt = mamujoco[0].parent
    with pytest.raises(FileNotFoundError, match="quality 'Expert' not found") as err:
        read_vault(vlt / "Expert")
    assert str(vlt) in str(err.value) and "qualities there: Medium-Replay" in str(err.value)
    with pytest.raises(FileNotFoundError, match="did you mean 'Medium-Replay'"):
        read_vault(vlt / "medium_replay")
    with pytest.raises(FileNotFoundError, match="does not exist") as err:
        read_vault(tmp_path / "gone.vlt" / "Good")
    assert str(tmp_path / "gone.vlt") in str(err.value)


def test_quality_without_metadata_or_store(tmp_path):
    quality = tmp_path / "a.vlt" / "Good"
    quality.mkdir(parents=True)
    with pytest.raises(FileNotFoundError, match="no metadata.json") as err:
        read_vault(quality)
    assert str(quality) in str(err.value)
    structure = {k: "(1, 5, 2)" for k in ("observations", "actions", "rewards", "terminals")}
    (quality / "metadata.json").write_text(json.dumps({"version": 1.2, "structure_shape": structure}))
    with pytest.raises(FileNotFoundError, match="manifest.ocdbt") as err:
        read_vault(quality)
    assert str(quality) in str(err.value)
    (quality / "metadata.json").write_text(json.dumps({"version": 2.0, "structure_shape": {}}))
    with pytest.raises(ValueError, match="version 2.0 is not supported"):
        read_vault(quality)


def _small(seed: int) -> dict[str, np.ndarray]:
    rec = Recorder(n=2, obs_dim=4, seed=seed)
    leaves = stack([rec.row([(4, "terminal")])])
    leaves["actions"] = np.zeros((1, 4 + EXTRA, 2, 2), np.float32)
    return leaves


def test_missing_leaf(tmp_path):
    leaves = _small(6)
    del leaves["terminals"]
    quality = write_vault(tmp_path / "a.vlt" / "Good", leaves, 4)
    with pytest.raises(ValueError, match="no 'terminals.' leaf") as err:
        read_vault(quality)
    assert str(quality) in str(err.value)
    listed = write_vault(tmp_path / "b.vlt" / "Good", _small(7), 4, skip_store=("terminals",))  # in metadata, not in the store
    with pytest.raises(ValueError, match="no 'terminals.' array") as err:
        vault_info(listed)
    assert str(listed) in str(err.value)


def test_empty_vault(tmp_path):
    quality = write_vault(tmp_path / "e.vlt" / "Good", _small(8), 0)
    with pytest.raises(ValueError, match="is empty"):
        read_vault(quality)


def test_missing_tensorstore_says_how_to_install(mamujoco, monkeypatch):
    monkeypatch.setitem(sys.modules, "tensorstore", None)
    with pytest.raises(ImportError, match=r"pip install -e '\.\[vault\]'"):
        read_vault(mamujoco[0])


def test_training_and_info_from_a_vault_path(tmp_path):
    """An OMAR-shaped simple_spread vault (B = 2, no state leaf) through `recipe data info` and the trainer."""
    import json
    import subprocess

    from recipe.config import RunConfig
    from recipe.train import train
    from tests.test_train import _recipe

    rng = np.random.default_rng(0)
    b, t, n = 2, 100, 3
    terminals = np.zeros((b, t, n), np.float32)
    terminals[:, 24::25] = 1.0  # 25-step episodes (OMAR's conversions end time limits with terminals)
    leaves = {
        "observations": rng.standard_normal((b, t, n, 18)).astype(np.float32),
        "actions": rng.uniform(-1, 1, (b, t, n, 5)).astype(np.float32),
        "rewards": rng.standard_normal((b, t, n)).astype(np.float32),
        "terminals": terminals,
        "truncations": np.zeros((b, t, n), np.float32),
    }
    quality = write_vault(tmp_path / "simple_spread.vlt" / "Expert", leaves, length=t)
    proc = subprocess.run([*_recipe(), "data", "info", str(quality), "--json"], capture_output=True, text=True, timeout=120, check=True)
    info = json.loads(proc.stdout.strip().splitlines()[-1])
    assert (info["agents"], info["obs_dim"], info["action_dim"], info["state_dim"], info["episodes"]) == (3, 18, 5, 54, 8)
    cfg = RunConfig(
        task="simple_spread",
        dataset=str(quality),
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
    assert train(cfg).status == "ok"


def _flagged_rows(tmp_path: Path, name: str, rows: list[list[int]], truncations: bool = False) -> Path:
    """B rows of episodes given by their row counts, a terminal on each episode's last row; a row's
    last episode given as a negative count is cut (left unflagged). obs[..., 0] = global row index."""
    b, t = len(rows), max(sum(abs(n) for n in r) for r in rows)
    terminals = np.zeros((b, t, 2), np.float32)
    for i, r in enumerate(rows):
        end = 0
        for n in r:
            end += abs(n)
            if n > 0:
                terminals[i, end - 1] = 1
    obs = np.broadcast_to(np.arange(b * t, dtype=np.float32).reshape(b, t, 1, 1), (b, t, 2, 3)).copy()
    trunc = np.zeros_like(terminals)
    if truncations:
        trunc[0, 0] = 1
    leaves = {"observations": obs, "actions": np.zeros((b, t, 2, 1), np.float32), "rewards": np.ones((b, t, 2), np.float32)}
    leaves |= {"terminals": terminals, "truncations": trunc}
    return write_vault(tmp_path / "t.vlt" / name, leaves, t)


def _ends(steps) -> list[tuple[int, str]]:
    """(length, how) of every episode the reader returns."""
    ends = np.flatnonzero(steps["terminated"] | steps["truncated"])
    lengths = np.diff(np.concatenate([[-1], ends]))
    return [(int(n), "terminated" if steps["terminated"][e] else "truncated") for n, e in zip(lengths, ends, strict=True)]


def test_time_limit_terminals_with_final_observation_rows(tmp_path):
    from recipe.data.vault import TimeLimitEnds

    path = _flagged_rows(tmp_path, "final", [[11, 5, 11]])
    steps, meta = read_vault(path, time_limit=TimeLimitEnds(10))
    assert _ends(steps) == [(10, "truncated"), (4, "terminated"), (10, "truncated")]
    rule = meta["time_limit_rule"]
    assert rule["final_observation_rows"] and rule["decided_by"] == "episode lengths" and rule["final_observation_rows_dropped"] == 3
    assert (meta["terminated_episodes"], meta["truncated_episodes"], meta["transitions"]) == (1, 2, 24)
    kept = steps["obs"][:, 0, 0].astype(int)
    assert 10 not in kept and 15 not in kept and 26 not in kept  # the final-observation rows are gone
    untouched, _ = read_vault(path)  # without the family's rule: three terminations
    assert _ends(untouched) == [(11, "terminated"), (5, "terminated"), (11, "terminated")]


def test_time_limit_terminals_without_final_rows_decided_by_lengths_or_the_layout(tmp_path):
    from recipe.data.vault import TimeLimitEnds

    steps, meta = read_vault(_flagged_rows(tmp_path, "plain", [[10, 4], [10, -4]]), time_limit=TimeLimitEnds(10))
    assert _ends(steps) == [(10, "truncated"), (4, "terminated"), (10, "truncated"), (4, "truncated")]  # the last: cut by its row
    assert not meta["time_limit_rule"]["final_observation_rows"] and meta["unfinished_episodes"] == 1
    assert (meta["terminated_episodes"], meta["truncated_episodes"]) == (1, 2)

    short = _flagged_rows(tmp_path, "short", [[5, 6]])  # no episode reaches the limit: the layout says
    steps, meta = read_vault(short, time_limit=TimeLimitEnds(10, final_observation_rows=True))
    assert _ends(steps) == [(4, "terminated"), (5, "terminated")] and meta["time_limit_rule"]["decided_by"] == "layout"
    steps, _ = read_vault(short, time_limit=TimeLimitEnds(10, final_observation_rows=False))
    assert _ends(steps) == [(5, "terminated"), (6, "terminated")]


def test_time_limit_rule_leaves_data_it_does_not_fit_alone(tmp_path):
    from recipe.data.vault import TimeLimitEnds

    steps, meta = read_vault(_flagged_rows(tmp_path, "long", [[15, 4]]), time_limit=TimeLimitEnds(10))
    assert _ends(steps) == [(15, "terminated"), (4, "terminated")] and not meta["time_limit_rule"]["applied"]
    steps, meta = read_vault(_flagged_rows(tmp_path, "recorded", [[10, 4]], truncations=True), time_limit=TimeLimitEnds(10))
    assert meta["time_limit_rule"] == {"applied": False, "why": "the Vault records truncations"}
