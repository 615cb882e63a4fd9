"""TD3's target: TD with target policy smoothing (Fujimoto et al. 2018, Sec. 5.3). The policy's
next action gets clipped Gaussian noise, a' = clip(pi(s') + clip(eps, -2.5 sigma, 2.5 sigma), -1, 1)
with eps ~ N(0, sigma^2), so Q is fitted to a neighbourhood of the action rather than to a sharp
peak the actor would exploit (TD3's sigma = 0.2, clip = 0.5: the 2.5 ratio is theirs). With the
critic's min over two heads and `actor_every=2` this is TD3; with extraction=brac, TD3+BC.
Discrete actions get no noise. The noise has its own CPU generator, seeded by the run's seed and
saved with the agent, so a run stays determined by its config and resumes exactly."""

from __future__ import annotations

import torch

from recipe import value
from recipe.value.td import TD

NOISE_CLIP = 2.5  # the clip in units of sigma (TD3: 0.5 / 0.2)


class TD3(value.TD3, TD):
    def __init__(self, target_noise: float = 0.2, seed: int = 0):
        super().__init__()
        self.target_noise = target_noise
        self.generator = torch.Generator().manual_seed(seed + 1)

    @classmethod
    def build(cls, cfg, critic):
        return cls(cfg.target_noise, cfg.seed)

    def _noise(self, like: torch.Tensor) -> torch.Tensor:
        # Drawn on the CPU (one small tensor per update), so a checkpoint resumes on any device.
        eps = torch.randn(like.shape, generator=self.generator).to(like.device, like.dtype)
        return (eps * self.target_noise).clamp(-NOISE_CLIP * self.target_noise, NOISE_CLIP * self.target_noise)

    def next_actions(self, batch, actor):
        mode = super().next_actions(batch, actor)
        if actor.discrete or self.target_noise == 0:
            return mode
        return (mode + self._noise(mode)).clamp(-1.0, 1.0)

    # The generator's state travels in the agent's state_dict (checkpoints resume the same draws).
    def get_extra_state(self):
        return {"generator": self.generator.get_state()}

    def set_extra_state(self, state):
        self.generator.set_state(state["generator"])
