"""MAC-Flow (Lee et al. 2025, "multi-agent coordination through flow matching"): behaviour cloning
by flow matching, distilled into a one-step decentralized actor that also climbs the critic.

Read from the authors' code (github.com/DongsuLeeTech/mac-flow, agents/macflow.py and
agents/discrete_macflow.py; their maths, not their code). Each agent, from its own observation
(agent id on the input; one set of weights for all agents, as theirs):
- the flow: a velocity field v(o, x_t, t) fitted to x_1 - x_0 on the line x_t = (1 - t) x_0 + t x_1
  from noise x_0 ~ N(0, I) to the dataset's action x_1 (t ~ U[0, 1]); Euler's method in
  `flow_steps` steps from noise turns it into a behaviour policy;
- the one-step actor mu(o, z), z ~ N(0, I): its loss is
  L = flow BC + alpha * ||mu(o, z) - flow(o, z)||^2 - Q(s, mu(o, z)) / sg(E|Q|),
  the flow's action (integrated from the same z) detached, Q the frozen critic (mean over heads).
The critic is the project's: their own is VDN with TD to the one-step actor's next action, which
is decomposition=vdn, value_learning=td here (decomposition=mix for the paper's figure).

Discrete actions (their SMAC agent): the flow moves in the space of one-hot vectors; the flow's
action is the argmax (over legal actions) of the integrated vector; the one-step actor gives logits,
distilled by cross-entropy to that argmax. Their Q term passes the argmax of the logits to the
critic, which carries no gradient, so their discrete actor never sees Q, nor the decomposition:
`macflow_discrete_q=argmax`, the default. `softmax` gives the critic the softmax over legal actions
(BRAC's relaxation in this project), so Q guides the actor (what this project ran before the setting). The greedy action
is the one-step actor's at z = 0 (their discrete evaluation; their continuous one draws z).

The authors' defaults (agents/macflow.py get_config; discrete in brackets): lr 3e-4, 4 x 512
[4 x 256] networks, LayerNorm on the critic only, discount 0.995 [0.99], Polyak 0.005, alpha 1
("tuned per environment") [3], flow_steps 10, Q term normalised [not], Q targets the mean of two
heads, 1M updates; SMAC batches of 32 x 20. Where ours differs: the critic's targets take the min
over heads (the project's critic); the time t enters the velocity field raw in both cases (their
discrete one embeds it in sines); their SMAC agent reads an LSTM encoding whose parameters its loss
never updates; ours reads the observation. Randomness (x_0, t, z) comes from the actor's own CPU
generator, seeded by the run and saved with it, so a run is determined by its config and resumes
exactly; such runs train alone (vmap refuses the draws).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from recipe import extract
from recipe.extract.base import Extraction
from recipe.nets import ILLEGAL_LOGIT, frozen_call, mlp, with_agent_ids
from recipe.normalize.scale import actor_q_scale


class FlowActor(nn.Module):
    """The flow (velocity field) and the one-step actor, both shared by all agents; the acting
    interface of recipe.nets.Actor (`mode`, `discrete`), so TD, evaluation and snapshots use it."""

    def __init__(self, obs_dim: int, n_agents: int, action_dim: int, discrete: bool, hidden_dim: int, hidden_layers: int, seed: int = 0):
        super().__init__()
        self.discrete, self.action_dim = discrete, action_dim
        self.onestep = mlp(obs_dim + n_agents + action_dim, action_dim, hidden_dim, hidden_layers)  # (o, id, z) -> action
        self.flow = mlp(obs_dim + n_agents + action_dim + 1, action_dim, hidden_dim, hidden_layers)  # (o, id, x_t, t) -> velocity
        self.generator = torch.Generator().manual_seed(seed + 2)  # TD3's noise has seed + 1

    def draw(self, shape: tuple[int, ...], like: torch.Tensor, uniform: bool = False) -> torch.Tensor:
        """Noise on the CPU generator (a checkpoint resumes on any device), moved to `like`'s device."""
        x = torch.rand(shape, generator=self.generator) if uniform else torch.randn(shape, generator=self.generator)
        return x.to(like.device, like.dtype)

    def onestep_out(self, obs: torch.Tensor, legal: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """[B, N, O], [B, N, A], noise [B, N, A] -> masked logits (discrete) or the unclipped action."""
        out = self.onestep(torch.cat([with_agent_ids(obs), z], -1)).float()
        return out.masked_fill(~legal, ILLEGAL_LOGIT) if self.discrete else out

    def mode(self, obs: torch.Tensor, legal: torch.Tensor) -> torch.Tensor:
        """Greedy action [B, N, A]: the one-step actor at z = 0, clipped to [-1, 1] or one-hot argmax."""
        out = self.onestep_out(obs, legal, torch.zeros_like(legal, dtype=obs.dtype))
        if self.discrete:
            return F.one_hot(out.argmax(-1), self.action_dim).to(obs.dtype)
        return out.clamp(-1.0, 1.0)

    def velocity(self, obs: torch.Tensor, x: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        return self.flow(torch.cat([with_agent_ids(obs), x, t], -1)).float()

    @torch.no_grad()
    def flow_action(self, obs: torch.Tensor, legal: torch.Tensor, z: torch.Tensor, steps: int) -> torch.Tensor:
        """The flow's action from noise z by Euler's method: clipped [B, N, A], or argmax indices [B, N]."""
        x = z
        for i in range(steps):
            x = x + self.velocity(obs, x, torch.full_like(x[..., :1], i / steps)) / steps
        return x.masked_fill(~legal, ILLEGAL_LOGIT).argmax(-1) if self.discrete else x.clamp(-1.0, 1.0)

    # The generator's state travels in the state_dict (checkpoints and policy files).
    def get_extra_state(self):
        return {"generator": self.generator.get_state()}

    def set_extra_state(self, state):
        self.generator.set_state(state["generator"])


def macflow_loss(agent, batch, steps: int, discrete_q: str = "argmax") -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """Flow BC + alpha * distillation - normalised Q; trains only the actor's two networks."""
    actor: FlowActor = agent.actor
    x1 = batch.actions  # [B, N, A], one-hot when discrete
    x0, t = actor.draw(x1.shape, x1), actor.draw((*x1.shape[:-1], 1), x1, uniform=True)
    flow_bc = (actor.velocity(batch.obs, (1 - t) * x0 + t * x1, t) - (x1 - x0)).pow(2).mean()
    z = actor.draw(x1.shape, x1)
    target = actor.flow_action(batch.obs, batch.legal, z, steps)
    out = actor.onestep_out(batch.obs, batch.legal, z)
    if actor.discrete:
        distill = F.cross_entropy(out.flatten(0, 1), target.flatten())
        # the authors': the critic sees the one-hot argmax, so Q moves no gradient into the actor
        action = F.one_hot(out.argmax(-1), actor.action_dim).to(out.dtype) if discrete_q == "argmax" else torch.softmax(out, -1)
    else:
        distill = (out - target).pow(2).mean()
        action = out.clamp(-1.0, 1.0)
    q = frozen_call(agent.critic, batch.obs, batch.state, action).mean(0)  # [B, K], mean over heads (theirs)
    q_term = (q / actor_q_scale(q)).mean()  # their normalize_q_loss; centring it (the actor remedy) moves no gradient
    loss = flow_bc + agent.alpha * distill - q_term
    metrics = {"actor_loss": loss.detach(), "actor_q": q.detach().mean(), "bc_loss": flow_bc.detach(), "distill_loss": distill.detach()}
    return loss, metrics


class MACFlow(extract.MACFlow, Extraction):
    @classmethod
    def build_actor(cls, spec, hidden_dim: int, hidden_layers: int, seed: int = 0) -> FlowActor:
        return FlowActor(spec.obs_dim, spec.n_agents, spec.action_dim, spec.discrete, hidden_dim, hidden_layers, seed)

    def __init__(self, flow_steps: int = 10, discrete_q: str = "argmax"):
        self.flow_steps, self.discrete_q = flow_steps, discrete_q

    @classmethod
    def build(cls, cfg) -> MACFlow:
        return cls(cfg.flow_steps, cfg.macflow_discrete_q)

    def loss(self, agent, batch, data_q):
        return macflow_loss(agent, batch, self.flow_steps, self.discrete_q)
