"""The fast paths compute what the default eager fp32 path computes: torch.compile (no recompiling
per alpha or expectile), CUDA graphs (on a GPU), bf16 autocast keeping values in fp32; and each
run reports where its time went."""

import copy

import pytest
import torch

from recipe.agent import Agent
from recipe.packed import train_packed
from recipe.run import TIMING_KEYS
from recipe.train import train
from tests.conftest import CONTINUOUS, random_data, tiny_config


def _updates(agent: Agent, n: int, device: str = "cpu") -> list[dict]:
    data = random_data(agent.spec).to(torch.device(device))
    gen = torch.Generator(device=device).manual_seed(0)
    out = []
    for _ in range(n):
        metrics = agent.update(data.sample(4, 5, gen))
        out.append({k: v.float().item() for k, v in metrics.items()})  # read each update: graphs overwrite their outputs
    return out


def _agent(device: str = "cpu", **overrides) -> Agent:
    torch.manual_seed(0)
    return Agent(tiny_config(device=device, **overrides), CONTINUOUS).to(torch.device(device))


@pytest.mark.slow
def test_compiled_update_matches_eager_and_compiles_once_for_every_alpha_and_expectile():
    from torch._dynamo.utils import counters

    axes = dict(decomposition="mix", value_learning="iql", extraction="awr")
    eager, compiled = _agent(**axes), _agent(**axes, compile=True)
    for e, c in zip(_updates(eager, 5), _updates(compiled, 5), strict=True):
        assert c == pytest.approx(e, rel=1e-4, abs=1e-5)
    for p, q in zip(eager.parameters(), compiled.parameters(), strict=True):
        torch.testing.assert_close(p, q, rtol=1e-4, atol=1e-5)
    frames = counters["frames"]["total"]
    for alpha, expectile in ((3.0, 0.9), (0.1, 0.55)):
        _updates(_agent(**axes, compile=True, alpha=alpha, expectile=expectile, seed=1), 2)
    assert counters["frames"]["total"] == frames, "a new alpha or expectile recompiled the update"


@pytest.mark.slow
def test_compiled_packed_runs_match_eager_packed_runs():
    def configs(compile_):
        return [tiny_config(task="two_step_game", num_updates=40, log_every=20, eval_every=40, seed=s, compile=compile_) for s in (0, 1)]

    for eager, compiled in zip(train_packed(configs(False)), train_packed(configs(True)), strict=True):
        for a, b in zip(eager.rows, compiled.rows, strict=True):
            numbers = [k for k, v in a.items() if k not in TIMING_KEYS and isinstance(v, float)]
            assert a.keys() == b.keys() and [b[k] for k in numbers] == pytest.approx([a[k] for k in numbers], rel=1e-4, abs=1e-5)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="CUDA graphs need a CUDA device")
def test_cuda_graph_updates_match_eager_updates_on_a_gpu():
    eager, graphed = _agent("cuda"), _agent("cuda", cuda_graphs=True)
    assert graphed._graphed is None
    for e, g in zip(_updates(eager, 8, "cuda"), _updates(graphed, 8, "cuda"), strict=True):  # 3 warm-up, capture, replays
        assert g == pytest.approx(e, rel=1e-4, abs=1e-5)
    assert graphed._graphed is not None and graphed._graphed.graph is not None
    for p, q in zip(eager.parameters(), graphed.parameters(), strict=True):
        torch.testing.assert_close(p, q, rtol=1e-4, atol=1e-5)


def test_bf16_keeps_values_actions_and_losses_in_fp32():
    fp32, bf16 = _agent(), _agent(precision="bf16")
    batch = random_data(CONTINUOUS).sample(4, 5, torch.Generator().manual_seed(0))
    with torch.autocast("cpu", dtype=torch.bfloat16):
        assert bf16.critic(batch.obs, batch.state, batch.actions).dtype == torch.float32
        assert bf16.actor.relaxed(batch.obs, batch.legal).dtype == torch.float32
    total, metrics = bf16(batch)
    assert total.dtype == torch.float32 and all(v.dtype == torch.float32 for v in metrics.values())
    # the same parameters, so the losses differ only by the bf16 matmuls of the hidden layers
    torch.testing.assert_close(total, fp32(batch)[0], rtol=0.05, atol=0.05)
    assert bf16.cfg.run_id() != fp32.cfg.run_id()


def test_execution_options_leave_the_run_id_alone_and_cuda_graphs_is_ignored_on_the_cpu():
    cfg = tiny_config()
    assert cfg.model_copy(update={"compile": True, "cuda_graphs": True}).run_id() == cfg.run_id()
    assert _updates(_agent(cuda_graphs=True), 2) == _updates(_agent(), 2)


def test_agent_update_moves_only_through_cached_parameter_lists():
    agent = _agent()
    before = copy.deepcopy(agent.state_dict())
    _updates(agent, 1)
    assert agent.trainable_parameters() is agent.trainable
    # the optimizer steps one flat buffer per network, and every trainable parameter is a view of one
    assert agent.optimizer.param_groups[0]["params"] == [f.params for f in agent.flats]
    assert [f.name for f in agent.flats] == ["actor", "critic"]
    buffers = {f.params.untyped_storage().data_ptr() for f in agent.flats}
    assert all(p.untyped_storage().data_ptr() in buffers for p in agent.trainable)
    moved = {k for k, v in agent.state_dict().items() if not torch.equal(v, before[k])}
    assert any(k.startswith("target_critic.") for k in moved) and any(k.startswith("actor.") for k in moved)


def test_summary_says_where_the_time_went():
    result = train(tiny_config(task="two_step_game", num_updates=40, log_every=10, eval_every=20))
    summary = result.summary()
    evals = [r["eval_seconds"] for r in result.rows if "eval_return_mean" in r]
    assert len(evals) == 2 and all(s > 0 for s in evals)
    assert summary["eval_seconds"] == pytest.approx(sum(evals))
    assert 0 < summary["eval_seconds"] < summary["wall_seconds"] and summary["updates_per_second"] > 0
    assert summary["pack_size"] == 1
