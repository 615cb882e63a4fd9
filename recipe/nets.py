"""Networks: ensembled critic MLP, shared-parameter actor, Polyak update, frozen_call()."""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0
ILLEGAL_LOGIT = -1e9  # finite, so a softmax over masked logits never produces NaN


def full_precision(x: torch.Tensor) -> torch.autocast:
    """A region without autocast: under precision=bf16 the output layers (Q, V, the action) stay fp32,
    so values keep their precision (bf16 resolves 100 only to about 0.5)."""
    return torch.autocast(x.device.type, enabled=False)


def with_agent_ids(obs: torch.Tensor) -> torch.Tensor:
    """[B, N, O] -> [B, N, O + N]: a one-hot agent id lets agents share parameters."""
    b, n, _ = obs.shape
    ids = torch.eye(n, device=obs.device, dtype=obs.dtype).expand(b, n, n)
    return torch.cat([obs, ids], dim=-1)


class EnsembleMLP(nn.Module):
    """H independent MLPs evaluated as one batched matmul per layer (no Python loop over heads).

    Input [B, D] (shared by every head) or [H, B, D]; output [H, B, out_dim].
    """

    def __init__(self, in_dim: int, out_dim: int, hidden_dim: int, hidden_layers: int, heads: int, layernorm: bool):
        super().__init__()
        dims = [in_dim] + [hidden_dim] * hidden_layers + [out_dim]
        self.heads, self.layernorm = heads, layernorm
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        self.ln_scales = nn.ParameterList()
        self.ln_shifts = nn.ParameterList()
        for i, (d_in, d_out) in enumerate(zip(dims[:-1], dims[1:], strict=True)):
            bound = 1.0 / math.sqrt(d_in)  # nn.Linear's default initialisation, per head
            self.weights.append(nn.Parameter(torch.empty(heads, d_in, d_out).uniform_(-bound, bound)))
            self.biases.append(nn.Parameter(torch.empty(heads, 1, d_out).uniform_(-bound, bound)))
            if layernorm and i < hidden_layers:
                self.ln_scales.append(nn.Parameter(torch.ones(heads, 1, d_out)))
                self.ln_shifts.append(nn.Parameter(torch.zeros(heads, 1, d_out)))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.dim() == 2:
            x = x.expand(self.heads, *x.shape)
        last = len(self.weights) - 1
        for i in range(last):
            x = batched_linear(x, self.weights[i], self.biases[i])  # [H, B, d_out]
            if self.layernorm:  # per-head affine in one op (layer_norm's own weight cannot differ by head)
                x = torch.addcmul(self.ln_shifts[i], F.layer_norm(x, x.shape[-1:]), self.ln_scales[i])
            x = F.relu_(x)  # in place: neither baddbmm's nor addcmul's backward needs its output; a new buffer costs as much as the op
        with full_precision(x):
            return batched_linear(x.float(), self.weights[last], self.biases[last])  # [H, B, out_dim]


def batched_linear(x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor) -> torch.Tensor:
    """[G, B, D] @ [G, D, O] + [G, 1, O], written so that one group's result is bit for bit the same
    whatever G is. A packed run (vmap over stacked members) multiplies G = K x heads groups where
    its run alone multiplies `heads`, so each member must not depend on how many run beside it:
    a one-column output is a product and a sum, not a matmul (a matmul of one group takes a
    matrix-vector kernel that rounds differently from the batched one, and baddbmm's fused bias
    rounds differently under vmap there). tests/test_packed.py compares packs and runs alone row by row."""
    if weight.shape[-1] == 1:
        return (x * weight.transpose(-1, -2)).sum(-1, keepdim=True) + bias
    return torch.baddbmm(bias, x, weight)


def _layer(linear: nn.Linear, x: torch.Tensor) -> torch.Tensor:
    """linear(x) as batched_linear computes it (one group): nn.Linear's fused addmm and its mm
    weight gradient round differently under a pack's vmap (for narrow inputs)."""
    flat = x.reshape(1, -1, x.shape[-1])
    return batched_linear(flat, linear.weight.t().unsqueeze(0), linear.bias).view(*x.shape[:-1], -1)


class Linear(nn.Linear):
    """nn.Linear (same parameters, same initialisation) computed as `_layer`: for the critic's own
    small networks (the mixers' hypernetworks), so a packed member equals its run alone."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return _layer(self, x)


def mlp(in_dim: int, out_dim: int, hidden_dim: int, hidden_layers: int) -> nn.Sequential:
    layers: list[nn.Module] = []
    d = in_dim
    for _ in range(hidden_layers):
        layers += [nn.Linear(d, hidden_dim), nn.ReLU(inplace=True)]  # Linear's backward needs its input, not its output
        d = hidden_dim
    layers.append(nn.Linear(d, out_dim))
    return nn.Sequential(*layers)


class Actor(nn.Module):
    """One policy network shared by all agents (agent id on the input), acting on its own observation.

    Continuous: Gaussian with mean tanh(mu(o)) and a learned state-independent std; mode = mean.
    Discrete: logits over actions, illegal ones masked; mode = argmax over legal actions.
    """

    def __init__(self, obs_dim: int, n_agents: int, action_dim: int, discrete: bool, hidden_dim: int, hidden_layers: int):
        super().__init__()
        self.discrete = discrete
        self.net = mlp(obs_dim + n_agents, action_dim, hidden_dim, hidden_layers)
        self.log_std = None if discrete else nn.Parameter(torch.zeros(action_dim))

    def logits(self, obs: torch.Tensor, legal: torch.Tensor, training: bool = False) -> torch.Tensor:
        """[B, N, O], [B, N, A] -> masked logits (discrete) or pre-tanh means (continuous) [B, N, A].
        `training`: the losses' path, each layer one batched matmul (see `_layer`); acting keeps
        nn.Linear's, which the committed behaviour policies' tier checksums were recorded with."""
        *trunk, head = self.net
        x = with_agent_ids(obs)
        for layer in trunk:
            x = _layer(layer, x) if training and isinstance(layer, nn.Linear) else layer(x)
        with full_precision(x):
            out = _layer(head, x.float()) if training else head(x.float())
        return out.masked_fill(~legal, ILLEGAL_LOGIT) if self.discrete else out

    def mode(self, obs: torch.Tensor, legal: torch.Tensor) -> torch.Tensor:
        """Greedy action [B, N, A]: one-hot argmax over legal actions, or tanh(mean)."""
        out = self.logits(obs, legal)
        if self.discrete:
            return F.one_hot(out.argmax(-1), out.shape[-1]).to(out.dtype)
        return torch.tanh(out)

    def relaxed(self, obs: torch.Tensor, legal: torch.Tensor) -> torch.Tensor:
        """Differentiable action for BRAC [B, N, A]: softmax over legal actions, or tanh(mean)."""
        out = self.logits(obs, legal, training=True)
        return torch.softmax(out, -1) if self.discrete else torch.tanh(out)

    def log_prob(self, obs: torch.Tensor, legal: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """Log-likelihood of the given actions [B, N]."""
        out = self.logits(obs, legal, training=True)
        if self.discrete:
            return (torch.log_softmax(out, -1) * actions).sum(-1)
        log_std = self.log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)
        z = (actions - torch.tanh(out)) / log_std.exp()
        return (-0.5 * z.pow(2) - log_std - 0.5 * math.log(2 * math.pi)).sum(-1)

    def bc_loss(self, obs: torch.Tensor, legal: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """Behaviour cloning per agent [B, N]: squared error of the mode, or cross-entropy."""
        return self.relaxed_and_bc(obs, legal, actions)[1]

    def relaxed_and_bc(self, obs: torch.Tensor, legal: torch.Tensor, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """BRAC's two terms from one forward pass: the relaxed action [B, N, A] and the BC loss [B, N]
        (for continuous actions the mode is the relaxed action, tanh(mean))."""
        out = self.logits(obs, legal, training=True)
        if self.discrete:
            return torch.softmax(out, -1), -(torch.log_softmax(out, -1) * actions).sum(-1)
        relaxed = torch.tanh(out)
        return relaxed, (relaxed - actions).pow(2).sum(-1)


@torch.no_grad()
def polyak_update(target: list[torch.Tensor], online: list[torch.Tensor], coefficient: float) -> None:
    """target <- (1 - c) * target + c * online, in one fused foreach op (parameter lists, cached by the caller)."""
    if len(target) != len(online):
        raise ValueError("target and online networks differ in structure")
    torch._foreach_lerp_(target, online, coefficient)


def frozen_call(module: nn.Module, *args: torch.Tensor) -> torch.Tensor:
    """module(*args) with its parameters detached: gradients reach the inputs, never the module.
    A functional call rather than toggling requires_grad, so it also works under torch.compile and
    vmap (the packed trainer), where the parameters are not leaves of their own."""
    params = {name: p.detach() for name, p in module.named_parameters()}
    return torch.func.functional_call(module, params, args)
