"""Mix: the QMIX-style monotonic mixer, Q_tot = f_mix(Q^1..Q^N; s) with dQ_tot/dQ^a >= 0.

Hypernetworks of the global state produce the mixing weights; their absolute value keeps the
mixer monotonic, so each agent's greedy action is the joint greedy action (IGM). The mixer's
parameters belong to this module, so the optimizer and the target copy both include them
(unless `freeze_mixer` keeps them at their initialization).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from recipe import decompose
from recipe.decompose.base import AgentUtilities, Decomposition
from recipe.envs.base import EnvSpec
from recipe.nets import Linear, full_precision
from recipe.options import STABILIZERS
from recipe.stabilize.base import MixerStabilizer


class MonotonicMixer(nn.Module):
    def __init__(self, n_agents: int, state_dim: int, embed_dim: int, hypernet_hidden_dim: int, stabilizer: MixerStabilizer | None = None):
        super().__init__()
        self.n_agents, self.embed_dim = n_agents, embed_dim
        self.hyper_w1 = nn.Sequential(Linear(state_dim, hypernet_hidden_dim), nn.ReLU(), Linear(hypernet_hidden_dim, n_agents * embed_dim))
        self.hyper_b1 = Linear(state_dim, embed_dim)
        self.hyper_w2 = nn.Sequential(Linear(state_dim, hypernet_hidden_dim), nn.ReLU(), Linear(hypernet_hidden_dim, embed_dim))
        self.hyper_b2 = nn.Sequential(Linear(state_dim, embed_dim), nn.ReLU(), Linear(embed_dim, 1))
        self.stabilizer = stabilizer if stabilizer is not None else STABILIZERS["none"](n_agents, state_dim)

    def forward(self, agent_qs: torch.Tensor, state: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """[H, B, N], [B, S] -> Q_tot [H, B, 1] and its slopes dQ_tot/dQ^a [H, B, N], in closed form:
        sum_e w2_e elu'(h_e) w1_ae (their sum over agents is the mixer's gain). The state's
        hypernetworks are shared by the heads."""
        b = state.shape[0]
        state = self.stabilizer.state(state)
        w1, w2 = self.stabilizer.weights(self.hyper_w1(state).view(b, self.n_agents, self.embed_dim), self.hyper_w2(state))
        b1 = self.hyper_b1(state)  # [B, E]
        b2 = self.hyper_b2(state)  # [B, 1]
        pre = torch.einsum("hbn,bne->hbe", agent_qs, w1) + b1  # [H, B, E]
        q_tot = (F.elu(pre) * w2).sum(-1, keepdim=True) + b2  # [H, B, 1]
        elu_slope = torch.where(pre > 0, torch.ones_like(pre), pre.exp())
        slopes = torch.einsum("hbe,bne->hbn", elu_slope * w2, w1)  # [H, B, N]
        return q_tot, slopes


class Mix(decompose.Mix, Decomposition):
    def __init__(
        self,
        spec: EnvSpec,
        hidden_dim: int,
        hidden_layers: int,
        heads: int,
        layernorm: bool,
        embed_dim: int,
        hypernet_hidden_dim: int,
        frozen: bool = False,
        stabilizer: MixerStabilizer | None = None,
    ):
        super().__init__(spec, hidden_dim, hidden_layers, heads, layernorm)
        self.utilities = AgentUtilities(spec, hidden_dim, hidden_layers, heads, layernorm)
        self.mixer = MonotonicMixer(spec.n_agents, spec.state_dim, embed_dim, hypernet_hidden_dim, stabilizer)
        self.mixer.requires_grad_(not frozen)  # frozen: the optimizer takes only trainable parameters

    @classmethod
    def build(cls, cfg, spec: EnvSpec) -> Mix:
        net = (cfg.hidden_dim, cfg.hidden_layers, cfg.critic_heads, cfg.critic_layernorm)
        stabilizer = STABILIZERS[cfg.mixer_stabilizer](spec.n_agents, spec.state_dim, cfg)
        sizes = dict(embed_dim=cfg.mixer_embed_dim, hypernet_hidden_dim=cfg.hypernet_hidden_dim)
        return cls(spec, *net, **sizes, frozen=cfg.freeze_mixer, stabilizer=stabilizer)

    def q_and_gain(self, obs, state, actions):
        _, q_tot, slopes = self._mixed(obs, state, actions)
        return q_tot, slopes.sum(-1)

    def q_values(self, obs, state, actions):
        return self._mixed(obs, state, actions)[1]

    def local(self, obs, state, actions):
        agent_qs, _, slopes = self._mixed(obs, state, actions)
        return agent_qs, slopes  # OMIGA's w_a(s): the mixer's local slopes

    def mix_local(self, values, state):
        return self.mixer(values.unsqueeze(0), state)[0][0]  # [B, 1]

    def _mixed(self, obs, state, actions):
        """Utilities [H, B, N], Q_tot [H, B, 1] and its slopes dQ_tot/dQ^a [H, B, N], in one pass."""
        agent_qs = self.utilities(obs, actions)
        with full_precision(agent_qs):  # Q_tot in fp32 under precision=bf16; the mixer is small
            q_tot, slopes = self.mixer(agent_qs, state)
        return agent_qs, self.checked(q_tot, obs), slopes

    def fit(self, states):
        self.mixer.stabilizer.fit(states)

    def gain_penalty(self, gain):
        return self.mixer.stabilizer.penalty(gain)
