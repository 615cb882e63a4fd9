"""OMIGA as options (issue 17): the linear state-weighted decomposition, the local value loss by
hand, the weighted BC, Mix's local weights, the V target, the authors' gradient clip (issue 28) and
the didactic game."""

import copy

import pytest
import torch

from recipe.agent import Agent
from recipe.config import RunConfig
from recipe.nets import with_agent_ids
from recipe.train import train
from tests.conftest import CONTINUOUS, DISCRETE, random_data, tiny_config


def _batch(spec):
    return random_data(spec).sample(4, 5, torch.Generator().manual_seed(0))


def _agent(spec, **cfg):
    torch.manual_seed(0)
    return Agent(tiny_config(value_learning="omiga", extraction="omiga", **cfg), spec)


@pytest.mark.parametrize("spec", [CONTINUOUS, DISCRETE], ids=["continuous", "discrete"])
def test_lin_is_a_state_weighted_sum_of_utilities_and_mixes_values_with_the_same_weights(spec):
    critic = _agent(spec, decomposition="lin").critic
    batch = _batch(spec)
    q, w = critic.local(batch.obs, batch.state, batch.actions)  # [H, B, N]
    weights, bias = critic.mixer(batch.state)
    assert (weights >= 0).all()
    torch.testing.assert_close(critic(batch.obs, batch.state, batch.actions), (q * weights).sum(-1, keepdim=True) + bias)
    torch.testing.assert_close(critic.mix_local(q[0], batch.state), critic(batch.obs, batch.state, batch.actions)[0])


def test_mix_local_weights_are_the_mixers_slopes_and_mix_local_is_the_mixer():
    critic = _agent(CONTINUOUS, decomposition="mix").critic
    batch = _batch(CONTINUOUS)
    q, w = critic.local(batch.obs, batch.state, batch.actions)
    leaf = q.detach().requires_grad_(True)
    q_tot, _ = critic.mixer(leaf, batch.state)
    (grad,) = torch.autograd.grad(q_tot.sum(), leaf)
    torch.testing.assert_close(w, grad)
    torch.testing.assert_close(critic.mix_local(q[1], batch.state), critic(batch.obs, batch.state, batch.actions)[1])


def test_the_local_value_loss_and_the_weighted_bc_by_hand():
    agent = _agent(CONTINUOUS, decomposition="vdn", omiga_alpha=0.5)  # VDN: every weight is 1
    batch = _batch(CONTINUOUS)
    with torch.no_grad():
        q = agent.target_critic.utilities(batch.obs, batch.actions).min(0).values  # [B, N]
        b, n, _ = batch.obs.shape
        v = agent.value.v(with_agent_ids(batch.obs).reshape(b * n, -1)).reshape(b, n)
        z = ((q - v) / 0.5).clamp(-10, 10)
        m = max(z.max().item(), -1.0)
        by_hand = (torch.exp(z - m) + torch.exp(torch.tensor(-m)) * v / 0.5).mean()
        bc = -(z.exp() * agent.actor.log_prob(batch.obs, batch.legal, batch.actions)).mean()
    losses = agent.losses(batch)
    torch.testing.assert_close(losses["value"][0].detach(), by_hand)
    torch.testing.assert_close(losses["actor"][0].detach(), bc)
    # Q_tot bootstraps from the target V_tot(s') = sum_a V^a(o'^a): no next action.
    with torch.no_grad():
        v_next = agent.value.target_v(with_agent_ids(batch.next_obs).reshape(b * n, -1)).reshape(b, n).sum(-1, keepdim=True)
        torch.testing.assert_close(agent.value.next_value(batch, agent.target_critic, agent.actor), v_next)


def test_the_local_value_is_an_in_sample_soft_maximum():
    """The loss's minimiser: V = (alpha / w) log E exp(w Q / alpha) over the dataset's actions."""
    agent = _agent(CONTINUOUS, decomposition="vdn", omiga_alpha=2.0)
    q = torch.tensor([1.0, 3.0, 5.0])
    v = torch.zeros((), requires_grad=True)
    optimizer = torch.optim.Adam([v], lr=0.05)
    for _ in range(3000):
        z = ((q - v) / agent.value.alpha).clamp(-10, 10)
        m = z.detach().max().clamp_min(-1.0)
        loss = (torch.exp(z - m) + torch.exp(-m) * v / agent.value.alpha).mean()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    torch.testing.assert_close(v.detach(), 2.0 * torch.log(torch.exp(q / 2.0).mean()), atol=2e-2, rtol=0)


def test_the_v_target_moves_only_by_polyak():
    agent = _agent(CONTINUOUS, decomposition="lin", polyak=0.1)
    target_before = [p.detach().clone() for p in agent.value.target_v.parameters()]
    agent.update(_batch(CONTINUOUS))
    for t0, o1, t1 in zip(target_before, agent.value.v.parameters(), agent.value.target_v.parameters(), strict=True):
        torch.testing.assert_close(t1, 0.9 * t0 + 0.1 * o1)
    assert not any(p.requires_grad for p in agent.value.target_v.parameters())


def test_omiga_refuses_what_it_cannot_run_with():
    with pytest.raises(ValueError, match="decomposition 'cen' has none"):
        RunConfig(decomposition="cen", value_learning="omiga")
    with pytest.raises(ValueError, match="needs value_learning=omiga"):
        RunConfig(value_learning="iql", extraction="omiga")
    assert RunConfig(value_learning="omiga", extraction="awr").value_learning == "omiga"  # its V serves AWR too
    assert RunConfig().run_id() == RunConfig(omiga_alpha=1.0).run_id()  # only omiga reads it


@pytest.mark.parametrize("decomposition", ["lin", "mix"])
def test_omiga_solves_the_didactic_game(decomposition):
    result = train(RunConfig(task="two_step_game", decomposition=decomposition, value_learning="omiga", extraction="omiga",
                             num_updates=400, eval_every=400, device="cpu"))  # fmt: skip
    assert result.status == "ok"
    assert result.summary()["eval_return_mean"] >= 7.0  # at least the safe joint action; random play earns 4.75


def test_each_networks_gradient_is_clipped_to_its_norm_as_the_authors_three_optimizers_do():
    agent = _agent(CONTINUOUS, decomposition="mix", omiga_grad_clip=1e-4)
    batch = _batch(CONTINUOUS)
    nets = lambda a: {"actor": a.actor, "critic": a.critic, "value": a.value}  # noqa: E731
    by_hand = copy.deepcopy(agent)
    by_hand.forward(batch)[0].backward()
    expected = {}
    for name, net in nets(by_hand).items():
        grads = [p.grad for p in net.parameters() if p.requires_grad and p.grad is not None]
        norm = torch.linalg.vector_norm(torch.stack([torch.linalg.vector_norm(g) for g in grads]))
        assert norm > 1e-4, name  # every network is clipped here
        expected[name] = [g * (1e-4 / (norm + 1e-6)) for g in grads]
    seen, step = {}, agent.optimizer.step

    def spy(*args, **kwargs):  # the gradients Adam steps with
        for n, net in nets(agent).items():
            seen[n] = [p.grad.clone() for p in net.parameters() if p.requires_grad and p.grad is not None]
        return step(*args, **kwargs)

    agent.optimizer.step = spy
    metrics = agent.update(batch)
    for name in expected:
        for got, want in zip(seen[name], expected[name], strict=True):
            torch.testing.assert_close(got, want)
    assert metrics["grad_norm"] > 3e-4  # the metric is the norm before clipping (divergence reads it)


def test_the_authors_clip_is_the_default_and_older_runs_keep_their_ids():
    assert RunConfig(value_learning="omiga", extraction="omiga", decomposition="lin").omiga_grad_clip == 1.0
    unclipped = RunConfig(value_learning="omiga", extraction="omiga", decomposition="lin", omiga_grad_clip=0.0)
    assert "omiga_grad_clip" not in unclipped.active()  # what every OMIGA run before the setting did: its id then
    assert RunConfig().run_id() == RunConfig(omiga_grad_clip=0.5).run_id()  # only omiga reads it
