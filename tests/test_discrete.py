"""Discrete control never picks an illegal action: not from the actor, not in evaluation."""

import numpy as np
import torch

from recipe.envs.base import EnvSpec, MultiAgentEnv, TimeStep
from recipe.evaluate import evaluate
from recipe.nets import Actor

SPEC = EnvSpec(n_agents=3, obs_dims=(6, 6, 4), state_dim=8, action_dim=7, discrete=True, episode_limit=30)


class MaskedEnv(MultiAgentEnv):
    """A real environment loop whose legal actions change every step; an illegal action raises."""

    spec = SPEC

    def reset(self, seed=None):
        self.rng = np.random.default_rng(seed)
        self.t = 0
        return self._timestep()

    def _timestep(self, terminated=False):
        self.legal = self.rng.random((3, 7)) < 0.3
        self.legal[np.arange(3), self.rng.integers(0, 7, 3)] = True
        obs = self.rng.standard_normal((3, 6)).astype(np.float32)
        obs[2, 4:] = 0
        return TimeStep(obs, self.rng.standard_normal(8).astype(np.float32), self.legal.copy(), np.ones(3, np.float32), terminated)

    def step(self, actions):
        actions = np.asarray(actions)
        assert actions.shape == (3,)
        if not self.legal[np.arange(3), actions].all():
            raise AssertionError(f"illegal action {actions} for legal {self.legal}")
        self.t += 1
        return self._timestep(terminated=self.t >= 30)


def test_actor_mode_and_relaxation_respect_legal_actions():
    torch.manual_seed(0)
    actor = Actor(6, 3, 7, discrete=True, hidden_dim=32, hidden_layers=2)
    obs = torch.randn(500, 3, 6) * 5
    legal = torch.rand(500, 3, 7) < 0.2
    legal[torch.arange(500), :, torch.randint(0, 7, (500,))] = True
    mode = actor.mode(obs, legal)
    assert torch.all(mode.sum(-1) == 1)
    assert legal[mode.bool()].all()
    probs = actor.relaxed(obs, legal)
    assert torch.all(probs[~legal] == 0)
    assert torch.isfinite(actor.log_prob(obs, legal, mode)).all()


def test_evaluation_never_steps_an_illegal_action():
    torch.manual_seed(1)
    actor = Actor(6, 3, 7, discrete=True, hidden_dim=32, hidden_layers=2)
    stats = evaluate(MaskedEnv(), actor, episodes=5, seed=0, device=torch.device("cpu"))
    assert stats["eval_return_mean"] == 30.0
