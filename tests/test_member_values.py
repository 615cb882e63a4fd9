"""A pack's members train at their own per-member values (issue 39): every registered option's
per_member params, plugins included, packed at two values equal their runs alone; an option that
keeps one as a Python value is refused at pack time, naming the param."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from recipe.options import AXES
from recipe.packed import MEMBER_FIELDS, pack_key, train_packed
from recipe.train import train
from tests.conftest import tiny_config
from tests.test_packed import _assert_same_run

ROOT = Path(__file__).resolve().parents[1]


def _two_values(field: str, declared: dict) -> tuple:
    """The field's default and another valid value: inside an option's param's bounds, or twice it
    (a shared field, alpha, declared by RunConfig itself)."""
    from recipe.config import RunConfig

    default = RunConfig.model_fields[field].default
    param = declared[field][0] if field in declared else None
    high = None if param is None else (param.lt if param.lt is not None else param.le)
    return default, (default + high) / 2 if high is not None else default * 2 if default else 1.0


def _short(**overrides):
    return tiny_config(num_updates=20, log_every=10, eval_every=20, eval_episodes=1, **overrides)


def member_cases() -> list[tuple[str, dict, str, tuple]]:
    """(id, the axes choosing an option, the per-member field it owns or reads, two values) for every
    registered option; the other axes at their defaults where the option is compatible with them."""
    from recipe.options import params

    declared = params()
    cases = []
    for axis, registry in AXES.items():
        for option in registry.options():
            for field in (f for f in MEMBER_FIELDS if f != "seed"):
                if field not in option.owned() and field not in option.reads:
                    continue
                values = _two_values(field, declared)
                if not isinstance(values[0], float):
                    continue
                axes = {axis: option.name}
                try:
                    alone = pack_key(tiny_config(**axes))[0] == "alone"
                except ValueError:
                    continue  # needs another axis's option (OMIGA's pair): covered by test_packed
                if alone:
                    continue  # `packs = False`: its runs train alone
                cases.append((f"{axis}={option.name}:{field}", axes, field, values))
    return cases


@pytest.mark.parametrize("axes, field, values", [c[1:] for c in member_cases()], ids=[c[0] for c in member_cases()])
def test_every_per_member_param_trains_each_member_as_its_run_alone(axes, field, values):
    configs = [_short(**axes, seed=s, **{field: v}) for s, v in zip((0, 1), values, strict=True)]
    assert getattr(configs[0], field) != getattr(configs[1], field)
    for packed, cfg in zip(train_packed(configs), configs, strict=True):
        assert packed.pack_size == 2
        _assert_same_run(packed, train(cfg))


def _python(plugins: str, *args: str) -> subprocess.CompletedProcess:
    """python ARGS with the options of the modules `plugins` registered ($RECIPE_OPTIONS)."""
    env = {**os.environ, "RECIPE_OPTIONS": plugins, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    return subprocess.run([sys.executable, *args], cwd=ROOT, env=env, capture_output=True, text=True)


def test_plugin_options_per_member_params_train_each_member_as_alone_too():
    test = f"{__file__}::test_every_per_member_param_trains_each_member_as_its_run_alone"
    proc = _python("tests.options_plugin", "-m", "pytest", "-q", "-p", "no:cacheprovider", test, "-k", "qiql")
    assert proc.returncode == 0 and "1 passed" in proc.stdout, proc.stdout[-2000:] + proc.stderr[-2000:]


def _plain_and_buffer_pack() -> None:
    """In the subprocess: the plain-float option's pack is refused, its tensor twin's trains as alone."""
    for name, refused in (("plain_scale_td", True), ("buffer_scale_td", False)):
        configs = [_short(value_learning=name, seed=s, v_scale=v) for s, v in ((0, 0.5), (1, 2.0))]
        results = train_packed(configs)
        if refused:
            assert [r.status for r in results] == ["failed", "failed"]
            assert "v_scale=[0.5, 2.0]" in results[0].error and "value_learning=plain_scale_td" in results[0].error, results[0].error
        else:
            for packed, cfg in zip(results, configs, strict=True):
                _assert_same_run(packed, train(cfg))


def test_an_option_keeping_a_per_member_value_as_a_float_is_refused_at_pack_time():
    code = "from tests.test_member_values import _plain_and_buffer_pack; _plain_and_buffer_pack(); print('checked')"
    proc = _python("tests.options_plain_value", "-c", code)
    assert proc.returncode == 0 and "checked" in proc.stdout, proc.stdout[-2000:] + proc.stderr[-3000:]
