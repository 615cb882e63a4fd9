"""Issue 16's arms and stabilizers: svn_only, the SGD critic, the mixer stabilizers and the gain."""

import pytest
import torch

from recipe.agent import Agent
from recipe.config import RunConfig
from recipe.decompose.mix import MonotonicMixer
from recipe.normalize.scale import svn_scale
from recipe.optim import Optimizers
from recipe.options import NORMALIZATIONS, STABILIZERS
from recipe.train import train
from tests.conftest import CONTINUOUS, random_data, tiny_config, without_timings

STATE_DIM, N, E = 6, 4, 8


def _mixer(name: str, **cfg) -> MonotonicMixer:
    torch.manual_seed(0)
    return MonotonicMixer(N, STATE_DIM, E, 16, STABILIZERS[name](N, STATE_DIM, RunConfig(**cfg) if cfg else None))


@pytest.mark.parametrize("name", ["none", "state_norm", "convex", "gain_penalty"])
def test_every_stabilizer_keeps_the_mixer_monotonic_and_its_closed_form_slopes_exact(name):
    mixer = _mixer(name)
    mixer.stabilizer.fit(torch.randn(500, STATE_DIM) * 5 + 3)
    for _ in range(3):
        qs = (torch.randn(2, 128, N) * 10).requires_grad_(True)
        state = torch.randn(128, STATE_DIM) * 5
        q_tot, slopes = mixer(qs, state)
        (grad,) = torch.autograd.grad(q_tot.sum(), qs)  # [H, B, N]: each sample's dQ_tot/dQ^a
        assert (grad >= 0).all()
        torch.testing.assert_close(slopes, grad)


def test_convex_weights_bound_the_gain_by_one_where_the_qmix_mixer_does_not():
    qs, state = torch.randn(2, 256, N) * 10, torch.randn(256, STATE_DIM) * 10
    assert _mixer("convex")(qs, state)[1].sum(-1).max() <= 1.0 + 1e-6  # the gain: the slopes' sum over agents
    assert _mixer("none")(qs, state)[1].sum(-1).max() > 1.0


def test_state_norm_feeds_the_hypernetworks_the_standardised_state():
    mixer, plain = _mixer("state_norm"), _mixer("none")  # same seed: the same hypernetworks
    states = torch.randn(1000, STATE_DIM) * torch.arange(1.0, 7.0) + 4.0
    mixer.stabilizer.fit(states)
    z = mixer.stabilizer.state(states)
    torch.testing.assert_close(z.mean(0), torch.zeros(STATE_DIM), atol=1e-5, rtol=0)
    torch.testing.assert_close(z.std(0), torch.ones(STATE_DIM))
    qs = torch.randn(2, 1000, N)
    torch.testing.assert_close(mixer(qs, states)[0], plain(qs, (states - states.mean(0)) / states.std(0))[0])


def test_the_gain_penalty_is_the_squared_excess_over_the_bound():
    penalty = STABILIZERS["gain_penalty"](N, STATE_DIM, RunConfig(mixer_gain_bound=2.0)).penalty
    gain = torch.tensor([[1.0, 3.0], [2.0, 6.0]])  # [H, B]
    torch.testing.assert_close(penalty(gain), torch.tensor((0 + 1 + 0 + 16) / 4))
    assert STABILIZERS["gain_penalty"](N, STATE_DIM).bound == N  # 0: VDN's gain, the number of agents


def test_the_penalty_reaches_the_mixer_only_through_the_critic_loss():
    agent = Agent(tiny_config(decomposition="mix", mixer_stabilizer="gain_penalty", mixer_gain_bound=1e-3), CONTINUOUS)
    batch = random_data(CONTINUOUS).sample(4, 5, torch.Generator().manual_seed(0))
    _, metrics = agent.losses(batch)["critic"]
    assert metrics["gain_penalty"] > 0 and metrics["mixer_gain_max"] >= metrics["mixer_gain_mean"] > 1e-3
    agent.zero_grad()
    agent.critic.gain_penalty(agent.critic.q_and_gain(batch.obs, batch.state, batch.actions)[1]).backward()
    assert all(p.grad is None for p in agent.actor.parameters())
    assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in agent.critic.mixer.parameters())


def test_mix_logs_the_gain_and_other_decompositions_do_not():
    batch = random_data(CONTINUOUS).sample(4, 5, torch.Generator().manual_seed(0))
    mix = Agent(tiny_config(decomposition="mix"), CONTINUOUS).update(batch)
    vdn = Agent(tiny_config(decomposition="vdn"), CONTINUOUS).update(batch)
    assert {"mixer_gain_mean", "mixer_gain_max"} <= set(mix) and "mixer_gain_mean" not in vdn


ARMS = [("none", False, False), ("actor", False, True), ("svn_only", True, False), ("svn", True, True)]


@pytest.mark.parametrize(("name", "svn", "actor"), ARMS)
def test_each_normalization_arm_applies_exactly_its_remedies(name, svn, actor):
    option = NORMALIZATIONS[name]
    assert (option.svn, option.actor) == (svn, actor)
    torch.manual_seed(0)
    agent = Agent(tiny_config(decomposition="mix", normalization=name), CONTINUOUS)
    batch = random_data(CONTINUOUS).sample(4, 5, torch.Generator().manual_seed(0))
    losses = agent.losses(batch)
    critic, m = losses["critic"]
    expected = m["td_loss_norm"] if svn else m["td_loss_raw"]
    torch.testing.assert_close(critic.detach(), expected + m["gain_penalty"])
    # The actor's loss: its Q term centred and scaled only under the remedy.
    torch.manual_seed(0)
    plain = Agent(tiny_config(decomposition="mix", normalization="none"), CONTINUOUS)
    same_actor = torch.allclose(losses["actor"][0], plain.losses(batch)["actor"][0])
    assert same_actor == (not actor)


def test_svn_divides_the_critic_gradient_by_sigma_squared_and_nothing_else():
    batch = random_data(CONTINUOUS).sample(4, 5, torch.Generator().manual_seed(0))
    grads = {}
    for name in ("none", "svn_only"):
        torch.manual_seed(0)
        agent = Agent(tiny_config(decomposition="mix", normalization=name), CONTINUOUS)
        losses = agent.losses(batch)
        agent.zero_grad()
        losses["critic"][0].backward()
        grads[name] = [p.grad.clone() for p in agent.critic.parameters()]
        if name == "svn_only":
            q = agent.critic(batch.obs, batch.state, batch.actions)
            sigma2 = svn_scale(q).pow(2)
    for raw, norm in zip(grads["none"], grads["svn_only"], strict=True):
        torch.testing.assert_close(norm * sigma2, raw, rtol=1e-4, atol=1e-6)


def test_an_sgd_critic_steps_by_its_gradient_and_the_actor_keeps_adam():
    cfg = tiny_config(decomposition="mix", critic_optimizer="sgd", critic_lr=0.1, critic_momentum=0.0)
    agent = Agent(cfg, CONTINUOUS)
    assert isinstance(agent.optimizer, Optimizers)
    sgd, adam = agent.optimizer.parts
    flats = {f.name: f for f in agent.flats}  # the optimizers step each network's flat buffer (recipe.flat)
    assert [p for g in sgd.param_groups for p in g["params"]] == [flats["critic"].params]
    assert {id(t) for t in flats["critic"].tensors} == {id(p) for p in agent.critic.parameters()}
    assert [p for g in adam.param_groups for p in g["params"]] == [flats["actor"].params]
    batch = random_data(CONTINUOUS).sample(4, 5, torch.Generator().manual_seed(0))
    before = [p.detach().clone() for p in agent.critic.parameters()]
    agent.update(batch)
    for b, p in zip(before, agent.critic.parameters(), strict=True):
        torch.testing.assert_close(p.detach(), b - 0.1 * p.grad)  # plain SGD: the step is lr x gradient
    assert RunConfig(critic_optimizer="adam").run_id() == RunConfig(critic_lr=0.5).run_id()  # SGD's fields only under sgd


def test_an_sgd_critic_run_resumes_to_the_same_rows(tmp_path):
    cfg = tiny_config(decomposition="mix", critic_optimizer="sgd", critic_lr=0.01, num_updates=120, log_every=20,
                      eval_every=60, checkpoint_every=40, checkpoint_dir=str(tmp_path))  # fmt: skip
    alone = train(cfg.model_copy(update={"checkpoint_dir": ""}))
    assert train(cfg, stop_at=50).status == "interrupted"
    resumed = train(cfg)
    assert resumed.status == "ok" and without_timings(resumed.rows) == without_timings(alone.rows)
