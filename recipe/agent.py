"""The agent owns actor, critic (+ mixer), target critic, IQL's V and one optimizer.

`losses(batch)` returns each loss with its metrics; `update(batch)` sums them, does one backward
and one optimizer step, and updates the target. Metrics stay on the device.
"""

from __future__ import annotations

import copy

import torch
from torch import nn

from recipe.batch import Batch
from recipe.build import build_decomposition, build_value_learning, normalization_flags
from recipe.config import RunConfig
from recipe.envs.base import EnvSpec
from recipe.extract.awr import awr_loss
from recipe.extract.brac import brac_loss
from recipe.nets import Actor, frozen, polyak_update
from recipe.normalize import td_loss
from recipe.value.base import bellman_target


class Agent(nn.Module):
    def __init__(self, cfg: RunConfig, spec: EnvSpec):
        super().__init__()
        self.cfg, self.spec = cfg, spec
        self.critic = build_decomposition(cfg, spec)
        self.target_critic = copy.deepcopy(self.critic).requires_grad_(False)
        self.actor = Actor(spec.obs_dim, spec.n_agents, spec.action_dim, spec.discrete, cfg.hidden_dim, cfg.hidden_layers)
        self.value = build_value_learning(cfg, self.critic)
        self.svn, self.normalize_actor = normalization_flags(cfg)
        # A tensor, not a Python float: a compiled update need not be rebuilt per alpha value.
        self.register_buffer("alpha", torch.tensor(float(cfg.alpha)))
        trainable = [p for p in self.parameters() if p.requires_grad]
        self.optimizer = torch.optim.Adam(trainable, lr=cfg.lr, foreach=True)

    def trainable_parameters(self) -> list[nn.Parameter]:
        return [p for group in self.optimizer.param_groups for p in group["params"]]

    def losses(self, batch: Batch) -> dict[str, tuple[torch.Tensor, dict[str, torch.Tensor]]]:
        cfg = self.cfg
        with torch.no_grad():
            reward = self.critic.group_rewards(batch.rewards)  # [B, K]
            next_value = self.value.next_value(batch, self.target_critic, self.actor)  # [B, K]
            target = bellman_target(reward, batch.done, next_value, cfg.discount)
        q = self.critic(batch.obs, batch.state, batch.actions)  # [H, B, K]
        out = {"critic": td_loss(q, target, self.svn), "value": self.value.loss(batch, self.target_critic)}
        if cfg.extraction == "brac":
            with frozen(self.critic):
                out["actor"] = brac_loss(batch, self.actor, self.critic, self.alpha, self.normalize_actor)
        else:
            out["actor"] = awr_loss(batch, self.actor, self.target_critic, self.value, self.alpha, self.normalize_actor, cfg.awr_max_weight)
        return out

    def update(self, batch: Batch) -> dict[str, torch.Tensor]:
        losses = self.losses(batch)
        total = sum(loss for loss, _ in losses.values())
        self.optimizer.zero_grad(set_to_none=True)
        total.backward()
        grads = [p.grad for p in self.trainable_parameters() if p.grad is not None]
        grad_norm = torch.nn.utils.get_total_norm(grads)
        self.optimizer.step()
        polyak_update(self.target_critic, self.critic, self.cfg.polyak)
        metrics = {"loss": total.detach(), "grad_norm": grad_norm}
        for _, m in losses.values():
            metrics.update(m)
        return metrics

    @torch.no_grad()
    def act(self, obs: torch.Tensor, legal: torch.Tensor) -> torch.Tensor:
        """Decentralized greedy actions [B, N, A]: each agent from its own observation."""
        return self.actor.mode(obs, legal)
