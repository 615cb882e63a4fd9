"""OMIGA's value learning (Wang et al. 2023, "implicit global-to-local value regularization"; maths
read from the authors' OMIGA.py, not copied). Q_tot bootstraps from V_tot(s') = sum_a w_a(s') V^a(o'^a)
+ b(s') of target networks (no next action: in-sample), and each agent's local V^a minimises

    L_V = E[ exp(z_a - m) + exp(-m) w_a V^a / alpha ],   z_a = clip(w_a (Q^a - V^a) / alpha, -10, 10),

with Q^a the target utility of the dataset action, w_a its weight in the target decomposition and
m = sg(max(max z, -1)) only rescaling against overflow: V^a becomes an in-sample soft maximum of
Q^a at temperature alpha / w_a. alpha: `omiga_alpha` (the authors' code: 10, hard-coded for every
task). Under Mix, w_a is the mixer's local slope dQ_tot/dQ^a and V_tot is the mixer applied to the
V^a (the authors' w(s) exists only for their linear mixer: our choice, see the README). V^a is one
network shared by the agents (agent id on the input), 2 hidden layers of `hidden_dim`, with a
Polyak target; utilities and weights take the min and the mean over the critic's heads."""

from __future__ import annotations

import copy

import torch

from recipe import value
from recipe.nets import EnsembleMLP, with_agent_ids
from recipe.value.base import ValueLearning

Z_CLIP = 10.0  # the authors' clamp on the exponent


class OMIGA(value.OMIGA, ValueLearning):
    @classmethod
    def build(cls, cfg, critic) -> OMIGA:
        return cls(critic.spec.obs_dim + critic.spec.n_agents, cfg.omiga_alpha, cfg.hidden_dim, cfg.hidden_layers, cfg.omiga_grad_clip)

    def __init__(self, in_dim: int, alpha: float, hidden_dim: int, hidden_layers: int, grad_clip: float = 0.0):
        super().__init__()
        self.max_grad_norm = grad_clip
        self.register_buffer("alpha", torch.tensor(float(alpha)))
        self.v = EnsembleMLP(in_dim, 1, hidden_dim, hidden_layers, heads=1, layernorm=False)
        self.target_v = copy.deepcopy(self.v).requires_grad_(False)

    def target_pairs(self):
        return list(self.target_v.parameters()), list(self.v.parameters())

    @staticmethod
    def local_v(net, obs: torch.Tensor) -> torch.Tensor:
        """V^a(o^a) [B, N] from one shared network."""
        b, n, _ = obs.shape
        x = with_agent_ids(obs)
        return net(x.reshape(b * n, -1)).reshape(b, n)

    def next_value(self, batch, target_critic, actor):
        return target_critic.mix_local(self.local_v(self.target_v, batch.next_obs), batch.next_state)

    def exponent(self, batch, target_critic) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """z [B, N] (through the online V^a), the weights w [B, N] and V^a [B, N]."""
        with torch.no_grad():
            q, w = target_critic.local(batch.obs, batch.state, batch.actions)  # [H, B, N] each
            q, w = q.min(0).values, w.mean(0)
        v = self.local_v(self.v, batch.obs)
        return (w * (q - v) / self.alpha).clamp(-Z_CLIP, Z_CLIP), w, v

    def loss(self, batch, data_q, target_critic):
        z, w, v = self.exponent(batch, target_critic)
        m = z.detach().max().clamp_min(-1.0)
        loss = (torch.exp(z - m) + torch.exp(-m) * w * v / self.alpha).mean()
        return loss, {"v_loss": loss.detach(), "v_mean": v.detach().mean(), "omiga_z_max": z.detach().max()}

    def baseline(self, batch, target_critic, actor):
        return target_critic.mix_local(self.local_v(self.target_v, batch.obs), batch.state)
