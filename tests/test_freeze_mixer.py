"""`freeze_mixer`: the mixer keeps its initialization while the agents' utilities train (the
paper's public code never trains its mixer); it applies only to mix, so it cannot split other runs."""

import torch

from recipe.config import RunConfig
from recipe.train import train


def _mixer_and_utilities(agent) -> tuple[list[torch.Tensor], list[torch.Tensor]]:
    critic = agent.critic
    return [p.detach().clone() for p in critic.mixer.parameters()], [p.detach().clone() for p in critic.utilities.parameters()]


def test_a_frozen_mixer_stays_at_its_initialization_and_the_utilities_train():
    cfg = dict(task="two_step_game", decomposition="mix", log_every=1, eval_every=1000)
    untrained = train(RunConfig(**cfg, num_updates=1, freeze_mixer=True)).agent
    frozen = train(RunConfig(**cfg, num_updates=60, freeze_mixer=True)).agent
    trained = train(RunConfig(**cfg, num_updates=60)).agent
    (mixer0, utilities0), (mixer1, utilities1), (mixer2, _) = map(_mixer_and_utilities, (untrained, frozen, trained))
    assert all(torch.equal(a, b) for a, b in zip(mixer0, mixer1, strict=True))  # same seed: same initialization, never moved
    assert not all(torch.equal(a, b) for a, b in zip(mixer0, mixer2, strict=True))  # the default trains it
    assert not all(torch.equal(a, b) for a, b in zip(utilities0, utilities1, strict=True))


def test_freeze_mixer_is_part_of_run_id_only_for_mix():
    assert RunConfig(decomposition="mix", freeze_mixer=True).run_id() != RunConfig(decomposition="mix").run_id()
    assert RunConfig(decomposition="vdn", freeze_mixer=True).run_id() == RunConfig(decomposition="vdn").run_id()
