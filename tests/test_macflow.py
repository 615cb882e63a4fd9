"""MAC-Flow as an extraction option (issue 17): its actor loss by hand, the flow's fit, Q reaching
the discrete actor, exact resumption of its draws, policy files, and the didactic game."""

import copy

import pytest
import torch
import torch.nn.functional as F

from recipe.agent import Agent
from recipe.config import RunConfig
from recipe.extract.macflow import FlowActor
from recipe.policy import load_policy, save_policy
from recipe.train import train
from tests.conftest import CONTINUOUS, DISCRETE, random_data, tiny_config


def _batch(spec):
    return random_data(spec).sample(4, 5, torch.Generator().manual_seed(0))


def _agent(spec, **cfg):
    torch.manual_seed(0)
    return Agent(tiny_config(extraction="macflow", value_learning="td", **cfg), spec)


@pytest.mark.parametrize(
    ("spec", "discrete_q"),
    [(CONTINUOUS, "argmax"), (DISCRETE, "argmax"), (DISCRETE, "softmax")],
    ids=["continuous", "discrete-argmax", "discrete-softmax"],
)
def test_the_actor_loss_by_hand(spec, discrete_q):
    agent = _agent(spec, decomposition="vdn", alpha=0.7, flow_steps=3, macflow_discrete_q=discrete_q)
    actor, batch = agent.actor, _batch(spec)
    gen = copy.deepcopy(actor.generator)  # the draws the loss will make, in its order: x_0, t, z
    x1 = batch.actions
    x0, t, z = torch.randn(x1.shape, generator=gen), torch.rand((*x1.shape[:-1], 1), generator=gen), torch.randn(x1.shape, generator=gen)
    with torch.no_grad():
        flow_bc = (actor.velocity(batch.obs, (1 - t) * x0 + t * x1, t) - (x1 - x0)).pow(2).mean()
        x = z
        for i in range(3):  # Euler, 3 steps
            x = x + actor.velocity(batch.obs, x, torch.full_like(x[..., :1], i / 3)) / 3
        out = actor.onestep_out(batch.obs, batch.legal, z)
        if spec.discrete:
            target = x.masked_fill(~batch.legal, -1e9).argmax(-1)
            distill = -(torch.log_softmax(out, -1) * F.one_hot(target, spec.action_dim)).sum(-1).mean()
            # the authors' critic sees the one-hot argmax of the logits; the relaxation their softmax
            action = F.one_hot(out.argmax(-1), spec.action_dim).float() if discrete_q == "argmax" else torch.softmax(out, -1)
        else:
            distill = (out - x.clamp(-1, 1)).pow(2).mean()
            action = out.clamp(-1, 1)
        q = agent.critic(batch.obs, batch.state, action).mean(0)  # [B, 1]
        by_hand = flow_bc + 0.7 * distill - (q / (q.abs().mean() + 1e-6)).mean()
    loss, metrics = agent.losses(batch)["actor"]
    torch.testing.assert_close(loss.detach(), by_hand)
    torch.testing.assert_close(metrics["distill_loss"], distill)


def test_the_flow_learns_the_behaviour_actions():
    """Flow matching on a dataset of two actions per observation: Euler integration from noise
    lands near one of them (a multimodal behaviour policy, which a Gaussian actor averages)."""
    torch.manual_seed(0)
    actor = FlowActor(obs_dim=2, n_agents=1, action_dim=1, discrete=False, hidden_dim=64, hidden_layers=2)
    obs = torch.zeros(256, 1, 2)
    x1 = torch.where(torch.arange(256) % 2 == 0, 0.8, -0.8).reshape(256, 1, 1)
    optimizer = torch.optim.Adam(actor.flow.parameters(), lr=3e-3)
    for _ in range(1500):
        x0, t = torch.randn_like(x1), torch.rand(256, 1, 1)
        loss = (actor.velocity(obs, (1 - t) * x0 + t * x1, t) - (x1 - x0)).pow(2).mean()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    a = actor.flow_action(obs, torch.ones(256, 1, 1, dtype=torch.bool), torch.randn(256, 1, 1), steps=10)
    assert (a - 0.8).abs().minimum((a + 0.8).abs()).median() < 0.15  # at the modes, not between them
    assert 0.25 < (a > 0).float().mean() < 0.75  # both modes


@pytest.mark.parametrize("discrete_q", ["argmax", "softmax"])
def test_q_reaches_the_discrete_one_step_actor_only_through_the_softmax(discrete_q):
    """The authors' discrete agent feeds argmax actions to the critic (no gradient: the one-step
    actor learns only by distillation); the softmax relaxation lets Q guide it."""
    agent = _agent(DISCRETE, decomposition="mix", macflow_discrete_q=discrete_q)
    agent.alpha.zero_()  # leave the Q term and the flow BC only
    loss_q_and_bc, _ = agent.losses(_batch(DISCRETE))["actor"]
    grads = torch.autograd.grad(loss_q_and_bc, list(agent.actor.onestep.parameters()), allow_unused=True)
    reached = sum(g.abs().sum() for g in grads if g is not None)
    assert (reached > 0) == (discrete_q == "softmax")


def test_the_authors_discrete_q_is_the_default_and_older_runs_keep_their_ids():
    softmax = RunConfig(task="two_step_game", extraction="macflow", value_learning="td", macflow_discrete_q="softmax")
    assert RunConfig(task="two_step_game", extraction="macflow", value_learning="td").macflow_discrete_q == "argmax"
    assert "macflow_discrete_q" not in softmax.active()  # what every run before the setting did: its id then
    assert "macflow_discrete_q" in softmax.model_copy(update={"macflow_discrete_q": "argmax"}).active()
    with pytest.raises(ValueError, match="macflow_discrete_q"):
        RunConfig(extraction="macflow", value_learning="td", macflow_discrete_q="gumbel")


def test_a_resumed_run_draws_the_same_noise():
    agent = _agent(CONTINUOUS, decomposition="vdn")
    batch = _batch(CONTINUOUS)
    agent.update(batch)
    state = copy.deepcopy(agent.state_dict())
    expected = agent.losses(batch)["actor"][0]
    resumed = _agent(CONTINUOUS, decomposition="vdn", seed=5)  # another seed: its generator differs until loaded
    resumed.load_state_dict(state)
    torch.testing.assert_close(resumed.losses(batch)["actor"][0], expected)


@pytest.mark.parametrize("spec", [CONTINUOUS, DISCRETE], ids=["continuous", "discrete"])
def test_a_policy_file_rebuilds_the_flow_actor(tmp_path, spec):
    agent = _agent(spec, decomposition="vdn")
    path = save_policy(tmp_path / "actor.pt", agent.actor, spec, "two_step_game", 16, 2, step=1, extraction="macflow")
    loaded, meta = load_policy(path)
    assert isinstance(loaded, FlowActor) and meta["extraction"] == "macflow"
    batch = _batch(spec)
    torch.testing.assert_close(loaded.mode(batch.obs, batch.legal), agent.actor.mode(batch.obs, batch.legal))


def test_macflow_runs_alone_and_reads_flow_steps():
    assert RunConfig().run_id() == RunConfig(flow_steps=3).run_id()  # only macflow reads it
    assert RunConfig(extraction="macflow").run_id() != RunConfig(extraction="macflow", flow_steps=3).run_id()
    from recipe.options import EXTRACTIONS

    assert not EXTRACTIONS["macflow"].packs


@pytest.mark.parametrize("decomposition", ["vdn", "mix"])
def test_macflow_solves_the_didactic_game(decomposition):
    """With Q reaching the actor (softmax); the authors' argmax actor only clones the uniform data."""
    result = train(RunConfig(task="two_step_game", decomposition=decomposition, value_learning="td", extraction="macflow",
                             macflow_discrete_q="softmax", num_updates=400, eval_every=400, hidden_dim=64, hidden_layers=2,
                             device="cpu"))  # fmt: skip
    assert result.status == "ok"
    assert result.summary()["eval_return_mean"] >= 7.0  # at least the safe joint action; random play earns 4.75


@pytest.mark.parametrize("spec", [CONTINUOUS, DISCRETE], ids=["continuous", "discrete"])
def test_the_actor_loss_trains_both_networks_and_nothing_else(spec):
    agent = _agent(spec, decomposition="mix")
    loss, _ = agent.losses(_batch(spec))["actor"]
    loss.backward()
    moved = {name for name, p in agent.named_parameters() if p.grad is not None and p.grad.abs().sum() > 0}
    assert any(n.startswith("actor.flow.") for n in moved) and any(n.startswith("actor.onestep.") for n in moved)
    assert all(n.startswith("actor.") for n in moved)
