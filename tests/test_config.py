import pytest
from pydantic import ValidationError

from recipe.cli.common import parse_overrides
from recipe.config import RunConfig
from recipe.options import AXES, DECOMPOSITIONS


def test_unknown_key_is_refused_with_a_suggestion():
    with pytest.raises(ValidationError, match="unknown config key 'decompostion'.*did you mean 'decomposition'"):
        RunConfig(decompostion="mix")


def test_bad_value_names_the_field_and_the_allowed_values():
    with pytest.raises(ValidationError) as info:
        RunConfig(decomposition="qmix")
    text = str(info.value)
    assert "decomposition" in text
    assert "allowed: cen, mix, vdn, dec" in text


def test_numeric_bounds_are_checked():
    with pytest.raises(ValidationError, match="expectile"):
        RunConfig(value_learning="iql", expectile=1.5)


def test_unknown_task_and_dataset_are_named():
    with pytest.raises(ValidationError, match="unknown task 'two_step_gme'.*did you mean 'two_step_game'"):
        RunConfig(task="two_step_gme")
    with pytest.raises(ValidationError, match="dataset: 'expert' is not a dataset of task 'two_step_game'.*allowed: uniform"):
        RunConfig(task="two_step_game", dataset="expert")


def test_paper_normalization_defaults_and_explicit_override():
    assert RunConfig(decomposition="mix").normalization == "svn"
    for d in ("cen", "vdn", "dec"):
        assert RunConfig(decomposition=d).normalization == "actor"
    for d in DECOMPOSITIONS.names():  # every registered decomposition declares its own
        assert RunConfig(decomposition=d).normalization == DECOMPOSITIONS[d].default_normalization
    assert RunConfig(decomposition="mix", normalization="none").normalization == "none"


@pytest.mark.parametrize("axis", ["decomposition", "value_learning", "extraction", "normalization"])
def test_an_unregistered_option_is_refused_naming_the_registered_ones(axis):
    with pytest.raises(ValidationError, match=f"{axis}: unknown option 'qmix'; allowed: {', '.join(AXES[axis].names())}"):
        RunConfig(**{axis: "qmix"})


def test_config_is_frozen():
    cfg = RunConfig()
    with pytest.raises(ValidationError):
        cfg.seed = 3


def test_run_id_drops_options_that_do_not_apply():
    td = [RunConfig(value_learning="td", expectile=e).run_id() for e in (0.7, 0.9)]
    assert td[0] == td[1]
    iql = [RunConfig(value_learning="iql", expectile=e).run_id() for e in (0.7, 0.9)]
    assert iql[0] != iql[1]
    assert RunConfig(device="cpu").run_id() == RunConfig(device="auto").run_id()
    assert RunConfig(seed=0).run_id() != RunConfig(seed=1).run_id()


def test_run_id_is_stable_across_processes_and_defaults():
    # Explicitly passing a default does not change the id; the id is a pure function of the values.
    assert RunConfig().run_id() == RunConfig(alpha=RunConfig().alpha).run_id()
    assert len(RunConfig().run_id()) == 16


def test_command_line_overrides_are_coerced():
    cfg = RunConfig(**parse_overrides(["seed=3", "alpha=2.5", "critic_layernorm=false", "decomposition=vdn"]))
    assert (cfg.seed, cfg.alpha, cfg.critic_layernorm, cfg.decomposition) == (3, 2.5, False, "vdn")
    with pytest.raises(ValueError, match="expected key=value"):
        parse_overrides(["seed"])


def test_run_id_ignores_mixer_and_awr_sizes_where_they_do_not_apply():
    assert RunConfig(decomposition="vdn", mixer_embed_dim=8).run_id() == RunConfig(decomposition="vdn").run_id()
    assert RunConfig(decomposition="mix", mixer_embed_dim=8).run_id() != RunConfig(decomposition="mix").run_id()
    assert RunConfig(extraction="brac", awr_max_weight=5).run_id() == RunConfig(extraction="brac").run_id()
    assert RunConfig(extraction="awr", awr_max_weight=5).run_id() != RunConfig(extraction="awr").run_id()


def test_an_option_added_later_keeps_every_run_id_until_it_is_used():
    from pydantic import create_model

    later = create_model("LaterRunConfig", __base__=RunConfig, new_option=(int, 0))
    for base in (RunConfig(), RunConfig(task="2ant", dataset="medium", decomposition="mix")):
        assert later(**base.model_dump()).run_id() == base.run_id()
        assert later(**base.model_dump(), new_option=1).run_id() != base.run_id()


def test_run_ids_are_pinned():
    # Every results store keys its runs by these ids: a change here orphans every stored run.
    assert RunConfig().run_id() == "699f31c6a29a26ca"
    assert RunConfig(task="2ant", dataset="medium", paper_scale=True).run_id() == "ddbca2b0c383166a"  # the paper's sizes


def test_execution_settings_keep_the_run_id_and_others_are_refused():
    cfg = RunConfig(task="two_step_game", seed=3)
    moved = cfg.executing(checkpoint_dir="/tmp/elsewhere", tracking="tensorboard")
    assert moved.checkpoint_dir == "/tmp/elsewhere" and moved.tracking == "tensorboard"
    # the id carried over is the one hashing it again gives (execution fields are not hashed)
    assert moved.run_id() == cfg.run_id() == RunConfig(**moved.model_dump()).run_id()
    with pytest.raises(ValueError, match="'seed' is not an execution setting"):
        cfg.executing(seed=4)
    with pytest.raises(ValueError, match="'no_such_field' is not an execution setting"):
        cfg.executing(no_such_field=1)
