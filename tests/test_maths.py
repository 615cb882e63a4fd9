"""The maths against hand-computed numbers, and batched implementations against plain loops."""

import math

import torch
import torch.nn.functional as F

from recipe.decompose.mix import MonotonicMixer
from recipe.extract.awr import awr_weights
from recipe.nets import EnsembleMLP
from recipe.normalize.scale import EPS, normalized_actor_q, svn_scale, td_loss
from recipe.value.base import bellman_target
from recipe.value.iql import expectile_loss


def test_bellman_target_by_hand():
    reward = torch.tensor([[1.0], [2.0], [0.5]])
    done = torch.tensor([0.0, 1.0, 0.0])  # the second transition terminated; truncation is done=0
    next_value = torch.tensor([[3.0], [4.0], [-1.0]])
    y = bellman_target(reward, done, next_value, discount=0.9)
    torch.testing.assert_close(y, torch.tensor([[1.0 + 0.9 * 3.0], [2.0], [0.5 - 0.9]]))


def test_expectile_loss_by_hand():
    diff = torch.tensor([-2.0, 1.0, 0.0])
    torch.testing.assert_close(expectile_loss(diff, 0.7), torch.tensor([0.3 * 4.0, 0.7 * 1.0, 0.0]))


def test_awr_weights_by_hand():
    w = awr_weights(torch.tensor([0.0, 1.0, 10.0, -1.0]), torch.tensor(2.0), max_weight=100.0)
    torch.testing.assert_close(w, torch.tensor([1.0, math.exp(2.0), 100.0, math.exp(-2.0)]))


def test_actor_remedy_by_hand():
    q = torch.tensor([[1.0], [3.0], [-2.0]], requires_grad=True)
    out = normalized_actor_q(q)
    mean, abs_mean = 2.0 / 3.0, 2.0
    torch.testing.assert_close(out.detach(), (q.detach() - mean) / (abs_mean + EPS))
    out.mean().backward()  # statistics are detached: d/dq of mean is 1 / (n * E|Q|)
    torch.testing.assert_close(q.grad, torch.full_like(q, 1.0 / (3 * (abs_mean + EPS))))


def _q_and_target(c: float = 1.0):
    g = torch.Generator().manual_seed(0)
    q = (torch.randn(2, 64, 1, generator=g) * 3 + 5) * c
    y = (torch.randn(64, 1, generator=g) * 3 + 5) * c
    return q.requires_grad_(True), y


def test_svn_loss_is_invariant_to_the_value_scale():
    base, _ = td_loss(*_q_and_target(1.0), svn=True)
    for c in (1e-2, 10.0, 1e3):
        scaled, _ = td_loss(*_q_and_target(c), svn=True)
        torch.testing.assert_close(scaled, base, rtol=1e-3, atol=0)  # eps = 1e-6 in the scale
        raw, _ = td_loss(*_q_and_target(c), svn=False)
        assert not math.isclose(raw.item(), td_loss(*_q_and_target(1.0), svn=False)[0].item(), rel_tol=1e-2)


def test_svn_gradient_is_plain_td_gradient_over_scale_squared():
    q, y = _q_and_target()
    (svn_grad,) = torch.autograd.grad(td_loss(q, y, svn=True)[0], q)
    (td_grad,) = torch.autograd.grad(td_loss(q, y, svn=False)[0], q)
    scale = svn_scale(q)  # MAD of min over heads + eps
    q_min = q.detach().min(0).values
    torch.testing.assert_close(scale, (q_min - q_min.mean()).abs().mean(0) + EPS)
    torch.testing.assert_close(svn_grad, td_grad / scale**2)


def test_ensemble_mlp_matches_a_loop_over_heads():
    torch.manual_seed(0)
    net = EnsembleMLP(7, 1, 16, 3, heads=3, layernorm=True)
    with torch.no_grad():  # non-trivial LayerNorm affine parameters
        for p in list(net.ln_scales) + list(net.ln_shifts):
            p.uniform_(0.5, 1.5)
    x = torch.randn(10, 7)
    out = net(x)  # [3, 10, 1]
    for h in range(3):
        z = x
        for i, (w, b) in enumerate(zip(net.weights, net.biases, strict=True)):
            z = F.linear(z, w[h].T, b[h, 0])
            if i < len(net.weights) - 1:
                z = F.layer_norm(z, (z.shape[-1],), net.ln_scales[i][h, 0], net.ln_shifts[i][h, 0])
                z = F.relu(z)
        torch.testing.assert_close(out[h], z)


def test_mixer_batched_over_heads_matches_qmix_per_head_loop():
    torch.manual_seed(0)
    mixer = MonotonicMixer(n_agents=3, state_dim=5, embed_dim=4, hypernet_hidden_dim=8)
    qs, state = torch.randn(2, 6, 3), torch.randn(6, 5)
    out, _ = mixer(qs, state)
    for h in range(2):  # pymarl's formulation, one head at a time
        w1 = mixer.hyper_w1(state).abs().view(6, 3, 4)
        hidden = F.elu(torch.bmm(qs[h].view(6, 1, 3), w1) + mixer.hyper_b1(state).view(6, 1, 4))
        y = torch.bmm(hidden, mixer.hyper_w2(state).abs().view(6, 4, 1)).view(6, 1) + mixer.hyper_b2(state)
        torch.testing.assert_close(out[h], y)


def test_mixer_is_monotonic_in_every_agent_utility():
    torch.manual_seed(0)
    mixer = MonotonicMixer(n_agents=4, state_dim=6, embed_dim=8, hypernet_hidden_dim=16)
    for _ in range(5):
        qs = (torch.randn(2, 256, 4) * 10).requires_grad_(True)
        state = torch.randn(256, 6) * 3
        (grad,) = torch.autograd.grad(mixer(qs, state)[0].sum(), qs)
        assert (grad >= 0).all()


def test_awr_remedy_standardises_the_advantage_so_weights_ignore_the_value_scale():
    import itertools

    from recipe.agent import Agent
    from tests.conftest import CONTINUOUS, random_data, tiny_config

    batch = random_data(CONTINUOUS).sample(4, 5, torch.Generator().manual_seed(0))
    weights = {}
    for normalization, scale in itertools.product(("actor", "none"), (1.0, 1000.0)):
        torch.manual_seed(0)
        agent = Agent(
            tiny_config(decomposition="vdn", extraction="awr", normalization=normalization, alpha=1.0, awr_max_weight=1e9), CONTINUOUS
        )
        with torch.no_grad():  # scale every value: the last layer of the per-agent critic
            agent.target_critic.utilities.net.weights[-1].mul_(scale)
            agent.target_critic.utilities.net.biases[-1].mul_(scale)
        weights[normalization, scale] = agent.losses(batch)["actor"][1]["awr_weight_max"]
    torch.testing.assert_close(weights["actor", 1.0], weights["actor", 1000.0], rtol=1e-3, atol=0)
    assert weights["none", 1000.0] > 10 * weights["none", 1.0]
