"""Gradient routing over the whole design space: each loss moves only its own parameters, the
mixer receives gradients, and target networks never do."""

import itertools

import pytest
import torch

from recipe.agent import Agent
from recipe.options import AXES
from tests.conftest import random_data, tiny_config

# Every registered option of every axis (an option added to the package is tested with no edit here).
AXIS_NAMES = ("decomposition", "value_learning", "extraction", "normalization")


def _valid(combo) -> bool:
    try:
        tiny_config(**dict(zip(AXIS_NAMES, combo, strict=True)))
    except ValueError:  # an option that needs others (OMIGA's policy needs OMIGA's values)
        return False
    return True


COMBOS = [c for c in itertools.product(*(AXES[a].names() for a in AXIS_NAMES)) if _valid(c)]


def _grads_after(agent: Agent, loss: torch.Tensor) -> dict[str, bool]:
    agent.zero_grad(set_to_none=True)
    loss.backward(retain_graph=True)
    return {name: p.grad is not None and bool(p.grad.abs().sum() > 0) for name, p in agent.named_parameters()}


def _moved(grads: dict[str, bool], prefix: str) -> bool:
    return any(v for k, v in grads.items() if k.startswith(prefix))


@pytest.mark.parametrize(("decomposition", "value_learning", "extraction", "normalization"), COMBOS)
def test_each_loss_moves_only_its_own_parameters(spec, decomposition, value_learning, extraction, normalization):
    cfg = tiny_config(decomposition=decomposition, value_learning=value_learning, extraction=extraction, normalization=normalization)
    torch.manual_seed(0)
    agent = Agent(cfg, spec)
    batch = random_data(spec).sample(4, 5, torch.Generator().manual_seed(0))
    losses = agent.losses(batch)

    critic = _grads_after(agent, losses["critic"][0])
    assert _moved(critic, "critic.")
    assert not _moved(critic, "actor.") and not _moved(critic, "value.")
    if decomposition == "mix":
        assert _moved(critic, "critic.mixer."), "the mixer must receive gradients from the TD loss"

    actor = _grads_after(agent, losses["actor"][0])
    assert _moved(actor, "actor.")
    assert not _moved(actor, "critic.") and not _moved(actor, "value.")

    if any(p.requires_grad for p in agent.value.parameters()):  # a V of its own (IQL's, OMIGA's)
        value = _grads_after(agent, losses["value"][0])
        assert _moved(value, "value.")
        assert not _moved(value, "critic.") and not _moved(value, "actor.")
    else:
        assert not losses["value"][0].requires_grad

    for name, p in agent.named_parameters():
        if name.startswith("target_critic."):
            assert not p.requires_grad and p.grad is None, name


def test_update_trains_the_mixer_and_moves_the_target_only_by_polyak(spec):
    cfg = tiny_config(decomposition="mix", polyak=0.1)
    torch.manual_seed(0)
    agent = Agent(cfg, spec)
    mixer_before = [p.detach().clone() for p in agent.critic.mixer.parameters()]
    online_before = [p.detach().clone() for p in agent.critic.parameters()]
    target_before = [p.detach().clone() for p in agent.target_critic.parameters()]
    optimised = {id(p) for p in agent.trainable_parameters()}
    assert all(id(p) in optimised for p in agent.critic.mixer.parameters())

    agent.update(random_data(spec).sample(4, 5, torch.Generator().manual_seed(0)))
    assert any(not torch.equal(b, p) for b, p in zip(mixer_before, agent.critic.mixer.parameters(), strict=True))
    for t0, o1, t1 in zip(target_before, agent.critic.parameters(), agent.target_critic.parameters(), strict=True):
        torch.testing.assert_close(t1, 0.9 * t0 + 0.1 * o1)
    assert any(not torch.equal(a, b) for a, b in zip(online_before, agent.critic.parameters(), strict=True))
