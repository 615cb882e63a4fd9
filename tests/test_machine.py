"""Threads are chosen from the work and the cores given, never inherited; `pack: auto` packs what
measured faster on this machine, measured once per structure and kept on disk."""

import json
import os

import pytest
import torch

import recipe.autopack as autopack
import recipe.train as train_module
from jobs.driver import make_packs
from recipe.machine import SMALL_WORK, cpu, run_threads, threads_for
from recipe.packed import pack_key
from tests.conftest import CONTINUOUS, tiny_config


@pytest.fixture
def no_thread_override(monkeypatch):
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)


def test_small_networks_get_one_thread_and_large_ones_every_core_given(no_thread_override):
    small = tiny_config(hidden_dim=64, batch_sequences=8, sequence_length=10)
    large = tiny_config(hidden_dim=512, batch_sequences=32, sequence_length=20)
    assert small.hidden_dim * small.batch_size < SMALL_WORK <= large.hidden_dim * large.batch_size
    assert threads_for(small, cores=2) == 1
    assert threads_for(large, cores=2) == 2
    assert threads_for(large, cores=1) == 1  # a Ray task given one CPU never takes two


def test_a_users_omp_num_threads_wins(monkeypatch):
    monkeypatch.setenv("OMP_NUM_THREADS", "3")
    assert threads_for(tiny_config(hidden_dim=64), cores=2) == 3


def test_a_run_trains_with_its_chosen_threads_and_puts_the_callers_back(no_thread_override, monkeypatch):
    seen = []
    real = train_module._train
    monkeypatch.setattr(train_module, "_train", lambda *a: seen.append(torch.get_num_threads()) or real(*a))
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        result = train_module.train(tiny_config(num_updates=5, log_every=5, eval_every=5), cores=2)
        assert result.status == "ok"
        assert seen == [1] and torch.get_num_threads() == 2
        with run_threads(tiny_config(hidden_dim=512, batch_sequences=32, sequence_length=20), cores=2) as n:
            assert n == torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)


def test_omp_wait_policy_is_passive_unless_the_user_set_one():
    import subprocess
    import sys

    code = "import os, recipe; print(os.environ['OMP_WAIT_POLICY'])"
    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    assert subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True).stdout.strip() == "PASSIVE"
    env["OMP_WAIT_POLICY"] = "ACTIVE"
    assert subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True).stdout.strip() == "ACTIVE"


def test_cpu_names_its_model_and_vector_units():
    c = cpu()
    assert c["cpu_model"] and c["cores"] >= 1
    assert set(c["cpu_units"].split("/")) <= {"AVX2", "AVX-512", "AMX", "none"}


def test_pack_auto_measures_once_per_structure_and_caches_the_choice(tmp_path, monkeypatch, no_thread_override):
    monkeypatch.setenv("RECIPE_DATA_DIR", str(tmp_path / "datasets"))
    group = [tiny_config(num_updates=5, seed=s) for s in range(4)]
    assert len({pack_key(c) for c in group}) == 1
    k = autopack.pack_size(group, cores=1)
    assert k in (1, 4)
    cache = json.loads((tmp_path / "speed" / "pack.json").read_text())
    (entry,) = cache.values()
    assert entry["solo"] > 0 and entry["packed"] > 0
    assert k == (4 if entry["packed"] >= autopack.GAIN * entry["solo"] else 1)

    def no_second_measurement(*args, **kwargs):
        raise AssertionError("measured again")

    monkeypatch.setattr(autopack, "measure", no_second_measurement)
    assert autopack.pack_size([c.model_copy(update={"seed": c.seed + 10}) for c in group], cores=1) == k  # other seeds, same structure
    # the chosen size drives the driver's packs; runs of another structure never share a pack
    other = [tiny_config(num_updates=5, seed=s, decomposition="vdn") for s in range(2)]
    monkeypatch.setattr(autopack, "measure", lambda cfg, spec, members, seconds=0.4: {"solo": 1.0, "packed": 10.0})
    packs = make_packs(group + other, "auto", cores=1)
    assert sorted(len(p) for p in packs) == sorted(([4] if k == 4 else [1] * 4) + [2])
    assert all(len({pack_key(c) for c in p}) == 1 for p in packs)


def test_pack_auto_weighs_compiling_against_the_runs_length(tmp_path, monkeypatch):
    # Packed twice as fast, but compiling the pack takes a minute and the runs alone one second:
    # short runs go alone, long ones pack (the measurement is cached per structure, not per length).
    monkeypatch.setenv("RECIPE_DATA_DIR", str(tmp_path / "datasets"))
    timed = {"solo": 100.0, "packed": 200.0, "solo_compile_s": 1.0, "packed_compile_s": 60.0}
    monkeypatch.setattr(autopack, "measure", lambda cfg, spec, members, seconds=0.4: timed)
    short = [tiny_config(num_updates=1_000, seed=s, compile=True) for s in range(4)]
    long = [c.model_copy(update={"num_updates": 100_000}) for c in short]
    assert autopack.pack_size(short, cores=1) == 1 and autopack.pack_size(long, cores=1) == 4


@pytest.mark.slow
def test_pack_auto_times_compiled_runs_compiled(tmp_path, monkeypatch, no_thread_override):
    monkeypatch.setenv("RECIPE_DATA_DIR", str(tmp_path / "datasets"))
    (entry,) = [autopack.measure(tiny_config(compile=True), CONTINUOUS, 2)]
    assert entry["solo_compile_s"] > 0.5 and entry["packed_compile_s"] > 0.5  # compiling, not an eager first update
    assert entry["solo"] > 0 and entry["packed"] > 0


def test_pack_auto_leaves_runs_that_cannot_pack_alone(tmp_path, monkeypatch):
    monkeypatch.setenv("RECIPE_DATA_DIR", str(tmp_path / "datasets"))
    sgd = [tiny_config(seed=s, critic_optimizer="sgd") for s in range(3)]  # two optimizers: trained alone
    assert autopack.pack_size(sgd) == 1 and autopack.pack_size(sgd[:1]) == 1
    assert not (tmp_path / "speed").exists()  # nothing measured
