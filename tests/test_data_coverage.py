"""Issue 29 item 5, OG-MARL's vault_utils in our tools: coverage in `recipe data stats` (a grid
over the principal axes, and OG-MARL's joint SACo for discrete actions) and `recipe data subsample
--by-return target --histogram FILE` (their subsample_bespoke). Synthetic datasets whose states,
actions and episode returns are known, so each number can be checked by hand."""

import json
import re

import numpy as np
import pytest

from recipe.cli import main
from recipe.data import coverage as cov
from recipe.data.store import load_dataset, save_dataset
from recipe.datatools import tools


def _steps(state: np.ndarray, actions: np.ndarray, returns=None, lengths=None) -> dict[str, np.ndarray]:
    """Steps in our format: state [T, S], actions [T, N, A]; episodes of `lengths` steps, each
    paying its `returns` entry as team return (spread evenly over its steps, the same to each agent)."""
    t, n, a = actions.shape
    lengths = np.full(1, t) if lengths is None else np.asarray(lengths)
    returns = np.zeros(len(lengths)) if returns is None else np.asarray(returns, float)
    assert lengths.sum() == t
    ends = np.cumsum(lengths) - 1
    rewards = np.repeat(returns / lengths, lengths)[:, None].repeat(n, 1)
    truncated = np.zeros(t, bool)
    truncated[ends] = True
    return {
        "obs": np.repeat(state[:, None, :], n, 1).astype(np.float32),
        "state": state.astype(np.float32),
        "actions": actions.astype(np.float32),
        "legal": np.ones((t, n, a), np.float32),
        "rewards": rewards.astype(np.float32),
        "terminated": np.zeros(t, bool),
        "truncated": truncated,
    }


def _episodic(n_episodes: int = 400, seed: int = 0) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Episodes of 5 to 14 steps with returns uniform in (0, 100), never on a bin edge of 10s."""
    rng = np.random.default_rng(seed)
    returns = rng.uniform(0, 100, n_episodes)
    returns = np.where(np.abs(returns - np.round(returns, -1)) < 0.05, returns + 0.1, returns)
    lengths = rng.integers(5, 15, n_episodes)
    t = int(lengths.sum())
    steps = _steps(rng.normal(size=(t, 4)), rng.uniform(-1, 1, (t, 2, 2)), returns, lengths)
    return steps, tools.episodes(steps)[2]


def test_grid_coverage_is_one_cell_for_one_state_and_grows_with_spread():
    rng = np.random.default_rng(0)
    t = 5000
    same = _steps(np.tile(rng.normal(size=(1, 6)), (t, 1)), np.tile([[[0.3, -0.2]] * 2], (t, 1, 1)))
    one = cov.coverage(same)
    assert one["states"]["occupied"] == 1 and one["state_actions"]["occupied"] == 1 and one["states"]["cells"] == cov.BINS**cov.AXES
    phase = rng.uniform(0, 2 * np.pi, t)  # a curve (a gait's cycle): 2 dimensions' worth of 6
    ring = np.stack([np.cos(phase + k) for k in range(6)], 1) + 0.01 * rng.normal(size=(t, 6))
    blob = rng.normal(size=(t, 6))
    actions = rng.uniform(-1, 1, (t, 2, 2))
    on_ring, spread = cov.coverage(_steps(ring, actions)), cov.coverage(_steps(blob, actions))
    assert 1 < on_ring["states"]["occupied"] < spread["states"]["occupied"]
    assert spread["states"]["share"] > 0.5 and on_ring["states"]["share"] < 0.25  # a ring fills little of its box
    assert on_ring["states"]["explained_variance"] > 0.99 and spread["states"]["explained_variance"] < 0.7
    assert cov.coverage(_steps(blob, actions)) == spread  # seeded: the same number twice
    assert "saco" not in spread  # continuous: every pair is unique, OG-MARL's SACo would say 1.0
    # One grid for two datasets: a narrow cluster fitted on the wide blob's grid occupies few of its cells
    narrow = _steps(0.1 * rng.normal(size=(t, 6)), actions)
    against = cov.coverage(narrow, reference=_steps(blob, actions), reference_name="blob")
    assert against["fitted_on"] == "blob" and against["states"]["occupied"] < 20 < cov.coverage(narrow)["states"]["occupied"]
    assert "transitions of blob" in cov.describe(against) and "states occupy" in cov.describe(against)


def test_sampled_rows_cap_the_count():
    rng = np.random.default_rng(1)
    big = _steps(rng.normal(size=(3 * cov.SAMPLE_ROWS // 2, 2)), rng.uniform(-1, 1, (3 * cov.SAMPLE_ROWS // 2, 1, 1)))
    assert cov.coverage(big)["sample_rows"] == cov.SAMPLE_ROWS
    assert cov.coverage(big)["states"]["cells"] == cov.BINS**2  # 2 state columns: 2 axes


def test_saco_matches_a_hand_count():
    # (state, joint action): (0,(0,1)) twice, (1,(0,1)), (1,(2,0)), (0,(0,2)), (2,(1,1)), (2,(1,1)) -> 5 unique of 7
    states = np.array([[0.0], [0.0], [1.0], [1.0], [0.0], [2.0], [2.0]])
    joint = [(0, 1), (0, 1), (0, 1), (2, 0), (0, 2), (1, 1), (1, 1)]
    actions = np.eye(3)[np.array(joint)]  # one-hot [T, N=2, A=3]
    steps = _steps(states, actions)
    assert cov.saco(steps) == pytest.approx(5 / 7)
    out = cov.coverage(steps, discrete=True)
    assert out["saco"] == pytest.approx(5 / 7) and "SACo 0.7143" in cov.describe(out)
    assert tools.stats(steps)["discrete"]  # what `recipe data stats` passes as `discrete`


def _histogram(tmp_path, name="target.json", **fields) -> str:
    path = tmp_path / name
    path.write_text(json.dumps(fields))
    return str(path)


def _kept(steps, edges) -> np.ndarray:
    bins = tools.return_bins(tools.episodes(steps)[2], edges)
    return np.array([(bins == b).sum() for b in range(len(edges) - 1)])


def test_target_subsample_follows_the_histogram(tmp_path):
    steps, returns = _episodic()
    edges, weights = [0, 20, 40, 60, 80, 100], [1, 0, 3, 4, 2]  # counts or shares: proportions count
    histogram = tools.read_histogram(_histogram(tmp_path, edges=edges, weights=weights))
    target = np.array(weights) / sum(weights)
    kept = tools.subsample(steps, n_episodes=50, by_return="target", histogram=histogram)
    assert list(_kept(kept, edges)) == [5, 0, 15, 20, 10]  # 50 x the shares, exactly
    for n in (7, 33, 61):  # every prefix: each bin within one episode of its share
        counts = _kept(tools.subsample(steps, n_episodes=n, by_return="target", histogram=histogram), edges)
        assert counts.sum() == n and np.abs(counts - n * target).max() < 1
    by_size = tools.subsample(steps, transitions=400, by_return="target", histogram=histogram, seed=3)
    counts = _kept(by_size, edges)
    assert 400 <= len(by_size["rewards"]) < 415 and np.abs(counts - counts.sum() * target).max() < 1
    other = tools.subsample(steps, n_episodes=50, by_return="target", histogram=histogram, seed=1)
    assert list(_kept(other, edges)) == [5, 0, 15, 20, 10] and not np.array_equal(other["rewards"], kept["rewards"])
    again = tools.subsample(steps, n_episodes=50, by_return="target", histogram=histogram, seed=1)
    assert np.array_equal(other["rewards"], again["rewards"])  # seeded
    # Only part of the returns' range: the episodes outside the edges are never kept
    high = tools.read_histogram(_histogram(tmp_path, "high.json", edges=[50, 75, 100], weights=[1, 1]))
    kept_high = tools.episodes(tools.subsample(steps, n_episodes=40, by_return="target", histogram=high))[2]
    assert kept_high.min() >= 50 and ((kept_high < 75).sum(), (kept_high >= 75).sum()) == (20, 20)


def test_target_subsample_refuses_what_the_dataset_cannot_follow(tmp_path):
    steps, returns = _episodic()
    in_bin = int(((returns >= 0) & (returns < 10)).sum())
    thin = tools.read_histogram(_histogram(tmp_path, edges=[0, 10, 100], weights=[1, 1]))  # half the episodes in [0, 10)
    most = 2 * in_bin
    assert len(tools.episodes(tools.subsample(steps, n_episodes=most, by_return="target", histogram=thin))[2]) == most
    with pytest.raises(ValueError, match=rf"followed by at most {most} episodes .*bin 0 \[0, 10\) .*holds {in_bin} episodes"):
        tools.subsample(steps, n_episodes=most + 1, by_return="target", histogram=thin)
    with pytest.raises(ValueError, match=r"--transitions 100000: .*at most"):
        tools.subsample(steps, transitions=100_000, by_return="target", histogram=thin)
    beyond = tools.read_histogram(_histogram(tmp_path, edges=[0, 100, 200, 300], weights=[1, 0, 2]))
    with pytest.raises(ValueError, match=r"field 'weights' gives weight to bins without any episode .*bin 2 \[200, 300\] \(weight 2\)"):
        tools.subsample(steps, n_episodes=5, by_return="target", histogram=beyond)
    with pytest.raises(ValueError, match="--by-return target and --histogram FILE go together"):
        tools.subsample(steps, n_episodes=5, by_return="target")


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (None, "no such file"),
        ("{not json", "not a JSON file"),
        ("[1, 2]", "expected a JSON object"),
        ({"weights": [1]}, "field 'edges' must be a list of finite numbers"),
        ({"edges": [0, 1], "weights": [1, "a"]}, "field 'weights' must be a list of finite numbers"),
        ({"edges": [0], "weights": []}, "field 'edges' needs at least 2 values"),
        ({"edges": [0, 2, 1], "weights": [1, 1]}, "field 'edges' must be strictly increasing"),
        ({"edges": [0, 1, 2], "weights": [1]}, r"field 'weights' has 1 values, 'edges' \(3 values\) make 2 bins"),
        ({"edges": [0, 1, 2], "weights": [1, -1]}, "field 'weights' must be non-negative"),
        ({"edges": [0, 1, 2], "weights": [0, 0]}, "field 'weights' must be non-negative and not all zero"),
        ({"edges": [0, 1], "weights": [1], "counts": [3]}, "unknown field"),
    ],
)
def test_bad_histogram_files_name_the_file_and_field(tmp_path, content, message):
    path = tmp_path / "h.json"
    if content is not None:
        path.write_text(content if isinstance(content, str) else json.dumps(content))
    with pytest.raises(ValueError, match=rf"--histogram {re.escape(str(path))}: {message}"):
        tools.read_histogram(path)


def test_cli_stats_coverage_and_target_subsample(tmp_path, capsys):
    steps, _ = _episodic()
    folder = tmp_path / "data"
    save_dataset(folder, steps, {"source": "test"})
    assert main(["data", "stats", str(folder), "--json"]) == 0
    info = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert info["coverage"]["fitted_on"] == "this dataset" and 1 < info["coverage"]["states"]["occupied"] <= 512
    assert info["coverage"]["sample_rows"] == len(steps["rewards"])
    assert main(["data", "stats", str(folder)]) == 0
    assert "coverage: states occupy" in capsys.readouterr().out
    edges, weights = [0, 50, 100], [3, 1]
    histogram = _histogram(tmp_path, edges=edges, weights=weights)
    out = tmp_path / "small"
    args = ["data", "subsample", str(folder), "--out", str(out), "--episodes", "40", "--by-return", "target", "--histogram", histogram]
    assert main([*args, "--seed", "2"]) == 0
    small, meta = load_dataset(out)
    assert meta["episodes"] == 40 and list(_kept(small, edges)) == [30, 10]
    assert meta["subsample"]["histogram"] == {"file": histogram, "edges": edges, "weights": weights, "kept": [30, 10]}
    assert meta["subsample"]["by_return"] == "target" and meta["subsample"]["seed"] == 2
    bad = _histogram(tmp_path, "bad.json", edges=[0, 50, 100], weights=[1, -1])
    assert main([*args[:-1], bad, "--out", str(tmp_path / "never")]) == 2
    assert f"--histogram {bad}: field 'weights' must be non-negative" in capsys.readouterr().err and not (tmp_path / "never").exists()


def test_oaco_matches_a_hand_count_per_agent_and_joint():
    # agent 0 sees the state, agent 1 sees it too (our _steps): (obs, own action) pairs per agent
    states = np.array([[0.0], [0.0], [1.0], [1.0]])
    joint = [(0, 1), (0, 2), (0, 1), (0, 1)]  # agent 0: (0,0) (0,0) (1,0) (1,0) -> 2; agent 1: (0,1) (0,2) (1,1) (1,1) -> 3
    steps = _steps(states, np.eye(3)[np.array(joint)])
    out = cov.oaco(steps)
    assert out["per_agent"] == [pytest.approx(2 / 4), pytest.approx(3 / 4)]
    assert out["joint"] == pytest.approx(3 / 4)  # joint rows: (0,0,0,1) (0,0,0,2) (1,0,1,1) (1,0,1,1)
    assert "OACo 0.7500 joint, per agent 0.5000, 0.7500" in cov.describe(cov.coverage(steps, discrete=True))
