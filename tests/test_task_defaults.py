"""Task-sized defaults (issue 25): environment tasks default to the study size the committed small
studies use, `paper_scale=true` keeps the paper's sizes (the global defaults), what is passed wins
over both, paper_scale stays out of run_id, and every committed spec still expands to its runs."""

import hashlib
from pathlib import Path

import pytest
import yaml

from analysis.adaptive import is_adaptive
from recipe.cli import main
from recipe.cli.common import parse_overrides
from recipe.config import SIZE_FIELDS, RunConfig
from recipe.tasks import STUDY_SIZE, get_task, study_size, task_names
from sweeps.expand import expand
from sweeps.spec import load_spec

ROOT = Path(__file__).resolve().parents[1]
PAPER = {k: RunConfig.model_fields[k].default for k in SIZE_FIELDS}
PAPER_SIZES = dict(hidden_dim=512, hidden_layers=4, batch_sequences=32, sequence_length=20, mixer_embed_dim=32, hypernet_hidden_dim=128)
STUDY = dict(hidden_dim=64, hidden_layers=2, batch_sequences=8, sequence_length=10, mixer_embed_dim=16, hypernet_hidden_dim=64)
ENV_TASKS = [n for n in task_names() if n != "two_step_game" and not n.startswith("mamujoco:")] + ["mamujoco:Walker2d:2x3"]
SPECS = sorted([*(ROOT / "sweeps").glob("*.yaml"), *(ROOT / "sweeps" / "small").glob("*.yaml")])


def _sizes(cfg: RunConfig) -> dict:
    return {k: getattr(cfg, k) for k in SIZE_FIELDS}


def test_the_global_defaults_are_the_papers_sizes():
    assert PAPER == PAPER_SIZES
    assert set(STUDY_SIZE["*"]) == set(SIZE_FIELDS) and all(set(v) <= set(SIZE_FIELDS) for v in STUDY_SIZE.values())


@pytest.mark.parametrize("task", ENV_TASKS)
def test_an_environment_task_defaults_to_the_study_size(task):
    expected = {**STUDY, "hidden_dim": 128} if task == "2ant" else STUDY
    assert get_task(task).defaults == study_size(task) == expected
    online = {"mode": "online"} if task.startswith("mamujoco:") else {}  # no dataset of its own
    assert _sizes(RunConfig(task=task, **online)) == expected
    assert _sizes(RunConfig(task=task, paper_scale=True, **online)) == PAPER


def test_the_study_size_is_the_committed_small_studies():
    """STUDY_SIZE is where the small specs' sizes come from (2ant's 2 x 128: the value-scale studies)."""
    for name in ("design_space", "design_space_v2", "discrete", "mix_longer", "mixer_stability_6halfcheetah", "offline_to_online"):
        fixed = yaml.safe_load((ROOT / "sweeps" / "small" / f"{name}.yaml").read_text())["fixed"]
        assert {k: fixed[k] for k in SIZE_FIELDS} == STUDY_SIZE["*"], name
    for name in ("svn_long", "svn_ablation", "mixer_stability_2ant"):
        fixed = yaml.safe_load((ROOT / "sweeps" / "small" / f"{name}.yaml").read_text())["fixed"]
        assert fixed["hidden_dim"] == study_size("2ant")["hidden_dim"] == 128, name


@pytest.mark.parametrize("task", ENV_TASKS)
def test_a_study_evaluates_over_the_papers_10_episodes_unless_its_spec_says_otherwise(task, tmp_path):
    """A 3-episode evaluation's standard error (about 0.06 on 2ant) exceeds the gaps a ranking resolves
    (issue 37): the study size reduces networks and batches, never the evaluation."""
    online = {"mode": "online"} if task.startswith("mamujoco:") else {}
    assert "eval_episodes" not in STUDY_SIZE["*"] and RunConfig(task=task, **online).eval_episodes == 10
    spec = tmp_path / "s.yaml"
    spec.write_text(f"name: s\nfixed: {{task: '{task}', mode: online}}\ngrid: {{decomposition: [mix]}}\n")
    assert expand(load_spec(spec))[0].eval_episodes == 10
    spec.write_text(f"name: s\nfixed: {{task: '{task}', mode: online, eval_episodes: 3}}\ngrid: {{decomposition: [mix]}}\n")
    assert expand(load_spec(spec))[0].eval_episodes == 3


def test_two_step_game_keeps_its_own_defaults():
    cfg = RunConfig(task="two_step_game")
    assert _sizes(cfg) == {**PAPER, "hidden_dim": 64, "hidden_layers": 2, "batch_sequences": 8, "sequence_length": 8}
    assert (cfg.num_updates, cfg.lr, cfg.alpha) == (1000, 1e-3, 0.1)
    paper = RunConfig(task="two_step_game", paper_scale=True)  # its sizes go, its other defaults stay
    assert _sizes(paper) == PAPER and (paper.num_updates, paper.lr, paper.alpha) == (1000, 1e-3, 0.1)


def test_what_is_passed_wins_over_the_task_and_paper_scale():
    explicit = dict(hidden_dim=256, sequence_length=5, mixer_embed_dim=8)
    for paper_scale, rest in ((False, STUDY), (True, PAPER)):
        cfg = RunConfig(task="3hopper", paper_scale=paper_scale, **explicit)
        assert _sizes(cfg) == {**rest, **explicit}
    cfg = RunConfig(**parse_overrides(["task=2ant", "paper_scale=true", "hidden_layers=3"]))  # as `recipe train` passes them
    assert cfg.paper_scale is True and _sizes(cfg) == {**PAPER, "hidden_layers": 3}
    assert _sizes(RunConfig(**parse_overrides(["task=2ant", "paper_scale=false"]))) == {**STUDY, "hidden_dim": 128}
    with pytest.raises(ValueError, match="paper_scale"):
        RunConfig(task="2ant", paper_scale="maybe")


def test_paper_scale_is_not_part_of_run_id():
    paper = RunConfig(task="2ant", **PAPER_SIZES)  # the check, every paper size given
    assert RunConfig(task="2ant", paper_scale=True).run_id() == paper.run_id()
    assert "paper_scale" not in RunConfig(task="2ant", paper_scale=True).active()
    assert RunConfig(task="2ant", dataset="medium", paper_scale=True).run_id() == "ddbca2b0c383166a"  # test_config's pinned paper-size id
    small = RunConfig(task="2ant", paper_scale=True, **{**STUDY, "hidden_dim": 128})
    assert small.run_id() == RunConfig(task="2ant").run_id() != paper.run_id()  # the resolved sizes are hashed
    own = dict(hidden_dim=64, hidden_layers=2, batch_sequences=8, sequence_length=8)  # two_step_game's sizes, given
    assert RunConfig(task="two_step_game", paper_scale=True, **own).run_id() == RunConfig().run_id()


def test_train_help_lists_every_task_and_its_defaults(capsys):
    with pytest.raises(SystemExit) as info:
        main(["train", "--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    assert "paper_scale (default False)" in out
    table = out[out.index("task defaults") :].splitlines()[1:]
    rows = {line.split(": ", 1)[0].strip(): line.split(": ", 1)[1] for line in table if line.startswith("  ")}
    assert list(rows) == task_names()
    for name, row in rows.items():
        for key, value in get_task(name).defaults.items():
            assert f"{key}={value}" in row, (name, key)
    assert rows["2ant"] == "batch_sequences=8 sequence_length=10 hidden_dim=128 hidden_layers=2 mixer_embed_dim=16 hypernet_hidden_dim=64"


def test_the_task_field_names_every_task():
    doc = RunConfig.model_fields["task"].description
    assert "so far" not in doc
    for name in task_names():
        assert name in doc, name


def _store(spec_path: Path) -> Path | None:
    """The committed store of a spec: results/<name>, owned by the sweeps/small/ spec of that name
    where there is one (sweeps/discrete.yaml is the paper's study; results/discrete is the small one's)."""
    name = load_spec(spec_path).name
    small = {load_spec(p).name for p in SPECS if p.parent.name == "small"}
    store = ROOT / "results" / name
    owns = spec_path.parent.name == "small" or name not in small
    return store if owns and ((store / "runs").is_dir() or name in IN_PROGRESS) else None


# Studies whose committed store is still filling (checkpointed, resumed by each session's `recipe
# sweep run`): their stored runs must be the spec's; the rest is to come. None now: design_space_10x's
# adaptive seeds completed in session 18, extraction_stability in session 17.
IN_PROGRESS: set[str] = set()


# The paper-scale specs have no committed store: their run ids are pinned here instead (a digest of
# the sorted ids, as every one expanded before task-sized defaults). A deliberate edit of one of
# these specs updates its digest.
PAPER_SPECS = {
    "figure_main.yaml": (16_384, "54207b4df72175ef"),
    "svn_ablation.yaml": (40, "ee669f4b4dd9cabf"),
    "discrete.yaml": (192, "07f9e4d27205938d"),
    "offline_to_online.yaml": (48, "4f7814615031dbe1"),
    "compatibility.yaml": (80, "b87264f402dbbcd5"),  # issue 28: the authors' OMIGA clip and MAC-Flow argmax
}


@pytest.mark.parametrize("path", SPECS, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_committed_spec_keeps_its_runs(path):
    """A committed store keeps every run of its spec (nothing missing, so still done); a paper-scale
    spec keeps its pinned runs and the paper's sizes wherever it names none."""
    spec = load_spec(path)
    store = _store(path)
    if is_adaptive(spec):  # its runs are what its stored results call for (analysis/adaptive.py)
        from analysis.study import load_study

        runs = load_study(str(path), str(store) if store else None)[1]
    else:
        runs = expand(spec)
    ids = sorted(cfg.run_id() for cfg in runs)
    if store is not None:
        from analysis import load

        stored = set(load(store).runs["run_id"]) if (store / "runs").is_dir() and any((store / "runs").iterdir()) else set()
        if spec.name in IN_PROGRESS:  # a long study landing over sessions: what it holds is its spec's
            assert stored <= set(ids), store
        else:
            assert set(ids) <= stored, store
    if path.parent.name == "sweeps" and path.name in PAPER_SPECS:
        assert spec.fixed.get("paper_scale") is True
        assert (len(ids), hashlib.sha256("\n".join(ids).encode()).hexdigest()[:16]) == PAPER_SPECS[path.name]
        for cfg in runs:
            assert all(getattr(cfg, k) == v for k, v in PAPER.items() if k not in spec.fixed and k not in spec.axes)
    assert store is not None or path.name in PAPER_SPECS, f"{path}: neither a committed store nor pinned runs"
