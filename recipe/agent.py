"""The agent owns actor, critic (+ mixer), target critic, IQL's V and one optimizer.

`losses(batch)` returns each loss with its metrics; `forward(batch)` sums them (the pure part of an
update, which torch.compile and the packed trainer's vmap take); `update(batch)` adds one backward,
one optimizer step and the target update. Metrics stay on the device.
"""

from __future__ import annotations

import contextlib
import copy
import os
import re
import warnings
from collections.abc import Callable

import torch
from torch import nn

from recipe.batch import Batch
from recipe.config import RunConfig
from recipe.envs.base import EnvSpec
from recipe.flat import Flat, flatten
from recipe.nets import polyak_update
from recipe.optim import build_optimizer, load_optimizer_state, optimizer_state
from recipe.options import DECOMPOSITIONS, EXTRACTIONS, NORMALIZATIONS, VALUE_LEARNING

Metrics = dict[str, torch.Tensor]
NETWORKS = ("actor", "critic", "value")  # each its own flat buffer, in this order


class Updates:
    """One update, shared by a run alone (Agent) and a packed run (PackedAgent): the summed loss
    (compiled on first use where asked), one backward, the gradient norm, one optimizer step, the
    Polyak target update; replayed as a CUDA graph when cuda_graphs is on and the batch is on CUDA.
    Each network's parameters and gradients are one flat buffer (recipe.flat), so a run alone and
    a pack's member take the same arithmetic. Subclasses give `loss_inputs`
    (what their `forward` takes) and `flats`."""

    cfg: RunConfig
    optimizer: torch.optim.Optimizer  # or recipe.optim.Optimizers (SGD critic beside Adam)
    flats: list[Flat]  # actor, critic, value (those with trainable parameters), in that order
    polyak_pairs: tuple[list[torch.Tensor], list[torch.Tensor]]
    _loss_fn: Callable | None = None  # forward, or its compiled form
    _graphed: GraphedUpdate | None = None
    updates: int = 0  # updates done (a resumed run sets it): actor_every counts on it
    max_grad_norm: float = 0.0  # each network's gradient clipped to this norm (0: not clipped); the value option's
    members_axis: bool = False  # metrics per member [K] (a pack) or one value [] (a run alone)
    members: int = 1  # K: a pack's tensors are stacked [K, ...]; a run alone's are not

    def loss_inputs(self, batch: Batch) -> tuple:
        return (batch,)

    def zero_grads(self) -> None:
        for f in self.flats:
            f.grads.zero_()

    def _rows(self, flat: Flat) -> list[torch.Tensor]:
        """A network's gradients, each as [K, elements]."""
        return [t.grad.view(self.members, -1) for t in flat.tensors]

    def _norms(self, flat: Flat) -> torch.Tensor:
        """Each member's gradient norm over one network [K]: the norm of its per-tensor norms, as
        torch.nn.utils.get_total_norm, reduced along rows (a column reduction rounds differently for each K)."""
        return torch.linalg.vector_norm(torch.stack([torch.linalg.vector_norm(g, dim=1) for g in self._rows(flat)], dim=-1), dim=-1)

    def grad_norm(self) -> torch.Tensor:
        """Each member's gradient norm over every network (the divergence check reads it)."""
        norm = torch.linalg.vector_norm(torch.stack([self._norms(f) for f in self.flats], dim=-1), dim=-1)  # [K]
        return norm if self.members_axis else norm[0]

    def clip_gradients(self) -> None:
        """Each network's gradient scaled to norm <= max_norm, as torch.nn.utils.clip_grad_norm_
        does (coefficient max_norm / (norm + 1e-6), at most 1), per member."""
        for f in self.flats:
            coef = (self.max_grad_norm / (self._norms(f) + 1e-6)).clamp(max=1.0).unsqueeze(1)  # [K, 1]
            for g in self._rows(f):
                g.mul_(coef)

    def optimizer_state(self) -> dict:
        return optimizer_state(self.optimizer, self.flats, self.trainable_parameters())

    def load_optimizer(self, saved: dict) -> None:
        load_optimizer_state(self.optimizer, saved, self.flats, self.trainable_parameters())

    def step(self, batch: Batch) -> Metrics:
        inputs = self.loss_inputs(batch)
        if self._loss_fn is None:
            self._loss_fn = compile_with_fallback(self.forward, *inputs, clear=self.zero_grads) if self.cfg.compile else self.forward
        total, metrics = self._loss_fn(*inputs)
        self.zero_grads()
        total.sum().backward()  # into the flat buffers; packed: members share no parameter, so each row is its own member's
        grad_norm = self.grad_norm()  # before clipping: what divergence reads
        if self.max_grad_norm:
            self.clip_gradients()
        self.updates += 1
        delayed = [f for f in self.flats if f.name == "actor"] if self.updates % self.cfg.actor_every else []
        for f in delayed:  # a delayed actor: Adam skips a buffer without a gradient
            f.params.grad = None
        self.optimizer.step()
        for f in delayed:
            f.params.grad = f.grads
        polyak_update(*self.polyak_pairs, self.cfg.polyak)
        return {**metrics, "grad_norm": grad_norm}

    def update(self, batch: Batch) -> Metrics:
        # A graph replays one fixed update, so a delayed actor's two kinds of update run eagerly.
        if self.cfg.cuda_graphs and batch.obs.device.type == "cuda" and self.cfg.actor_every == 1:
            if self._graphed is None:
                self._graphed = GraphedUpdate(self.step, self.optimizer)
            return self._graphed(batch)
        return self.step(batch)


class Agent(Updates, nn.Module):
    def __init__(self, cfg: RunConfig, spec: EnvSpec):
        super().__init__()
        self.cfg, self.spec = cfg, spec
        self.critic = DECOMPOSITIONS[cfg.decomposition].build(cfg, spec)
        self.target_critic = copy.deepcopy(self.critic).requires_grad_(False)
        extraction = EXTRACTIONS[cfg.extraction]
        self.actor = extraction.build_actor(spec, cfg.hidden_dim, cfg.hidden_layers, cfg.seed)
        self.value = VALUE_LEARNING[cfg.value_learning].build(cfg, self.critic)
        self.extraction = extraction.build(cfg)
        self.normalization = NORMALIZATIONS[cfg.normalization]  # its hooks: the critic's loss, the actor's Q and advantage
        # A tensor, not a Python float: a compiled update need not be rebuilt per alpha value.
        self.register_buffer("alpha", torch.tensor(float(cfg.alpha)))
        # Parameter lists built once (module.to() keeps the Parameter objects, so they stay valid).
        self.trainable = [p for p in self.parameters() if p.requires_grad]
        targets, onlines = self.value.target_pairs()  # OMIGA's V has a target of its own
        self.polyak_pairs = (list(self.target_critic.parameters()) + targets, list(self.critic.parameters()) + onlines)
        self.max_grad_norm = self.value.max_grad_norm
        self.flats: list[Flat] = []
        self.build_flats()

    def build_flats(self) -> None:
        """The flat buffers and the optimizer over them, on the parameters' current device (again
        after .to(), which moves each parameter apart from its buffer)."""
        groups = {net: [p for p in getattr(self, net).parameters() if p.requires_grad] for net in NETWORKS}
        if sum(len(g) for g in groups.values()) != len(self.trainable):
            raise ValueError("Agent: a trainable parameter outside actor, critic and value (recipe.flat needs each in one network)")
        self.flats = [flatten(net, params) for net, params in groups.items() if params]
        self.optimizer = build_optimizer(self.cfg, self.flats)

    def _apply(self, fn, recurse=True):
        out = super()._apply(fn, recurse)
        if self.flats and self.flats[0].params.device != self.trainable[0].device:
            self.build_flats()
        return out

    def trainable_parameters(self) -> list[nn.Parameter]:
        return self.trainable

    def losses(self, batch: Batch) -> dict[str, tuple[torch.Tensor, Metrics]]:
        cfg = self.cfg
        with torch.no_grad():
            reward = self.critic.group_rewards(batch.rewards)  # [B, K]
            next_value = self.value.next_value(batch, self.target_critic, self.actor)  # [B, K]
            target = self.value.target(reward, batch, next_value, cfg.discount)
            # Target Q of the dataset actions: IQL's V and AWR's advantage both need it; computed once.
            uses_data_q = self.value.uses_data_q or self.extraction.uses_data_q
            data_q = self.target_critic(batch.obs, batch.state, batch.actions).min(0).values if uses_data_q else None  # [B, K]
        q, gain = self.critic.q_and_gain(batch.obs, batch.state, batch.actions)  # [H, B, K], [H, B] or None
        return {
            "critic": critic_loss(self.critic, q, gain, target, self.normalization),
            "value": self.value.loss(batch, data_q, self.target_critic),
            "actor": self.extraction.loss(self, batch, data_q),
        }

    def forward(self, batch: Batch) -> tuple[torch.Tensor, Metrics]:
        """The summed loss [] and the metrics of one update (nothing is stepped)."""
        with autocast(self.cfg.precision, batch.obs.device):
            losses = self.losses(batch)
        total = sum(loss for loss, _ in losses.values())
        metrics = {"loss": total.detach()}
        for _, m in losses.values():
            metrics.update(m)
        return total, metrics

    def fit(self, data) -> None:
        """Before training: the critic and its target see the offline dataset's state statistics."""
        for critic in (self.critic, self.target_critic):
            critic.fit(data.state)

    @torch.no_grad()
    def act(self, obs: torch.Tensor, legal: torch.Tensor) -> torch.Tensor:
        """Decentralized greedy actions [B, N, A]: each agent from its own observation."""
        return self.actor.mode(obs, legal)


def critic_loss(critic, q: torch.Tensor, gain: torch.Tensor | None, target: torch.Tensor, normalization) -> tuple[torch.Tensor, Metrics]:
    """The TD loss (the normalization's: SVN's where asked) plus the mixer stabilizer's penalty, with the mixer's
    gain (sum over agents of dQ_tot/dQ^a; mean and max over heads and batch) as diagnostics where there is a mixer."""
    loss, metrics = normalization.critic_loss(q, target)
    if gain is None:
        return loss, metrics
    penalty = critic.gain_penalty(gain)
    g = gain.detach()
    return loss + penalty, {**metrics, "mixer_gain_mean": g.mean(), "mixer_gain_max": g.max(), "gain_penalty": penalty.detach()}


def autocast(precision: str, device: torch.device) -> contextlib.AbstractContextManager:
    """bf16: matmuls in bfloat16 under autocast (the critic's output layer and the losses stay fp32,
    see nets.EnsembleMLP); fp32: nothing. No weight-cast cache, so CUDA graph capture works."""
    if precision == "bf16":
        return torch.autocast(device.type, dtype=torch.bfloat16, cache_enabled=False)
    return contextlib.nullcontext()


def compile_with_fallback(fn: Callable, *args, clear: Callable[[], None]) -> Callable:
    """torch.compile(fn), compiled now on a probe forward and backward of fn(*args) (`clear` then
    zeroes the probe's gradients), so that a failure (no C++ compiler, an unsupported op) falls back
    to eager here rather than in the middle of a run. Shapes are static; alpha and expectile are
    tensors, so runs that differ only in them reuse the compiled code."""
    use_compile_cache()
    compiled = torch.compile(fn, dynamic=False)
    try:
        compiled(*args)[0].sum().backward()
    except Exception as exc:  # noqa: BLE001 - any compiler failure means: run eagerly
        warnings.warn(f"torch.compile failed, running eagerly: {type(exc).__name__}: {exc}", stacklevel=2)
        return fn
    finally:
        clear()
    return compiled


def use_compile_cache() -> None:
    """Inductor's and AOTAutograd's on-disk caches (torch's own, on by default) in the project's
    cache, one folder per torch version and CPU, rather than /tmp: a new process, a resumed study
    and the next session on the machine find a structure compiled (what is left is dynamo's
    tracing; a second agent of the structure in the same process compiles nothing; docs/speed.md
    has the seconds). A TORCHINDUCTOR_CACHE_DIR of the user's wins."""
    from recipe.data.meta import cache_dir
    from recipe.machine import cpu

    c = cpu()
    name = re.sub(r"[^A-Za-z0-9.]+", "-", f"torch-{torch.__version__}-{c['cpu_model']}-{c['cpu_units']}").strip("-")
    os.environ.setdefault("TORCHINDUCTOR_CACHE_DIR", str(cache_dir().parent / "compile" / name))


class GraphedUpdate:
    """A whole update (losses, backward, optimizer, Polyak) captured once as a CUDA graph and then
    replayed: each batch is copied into static input tensors, and the metrics come back in static
    output tensors, overwritten by the next update (the loop reads them before that). The first
    `warmup` updates run normally on a side stream, as capture requires (they are real updates).
    The optimizer becomes capturable: its step counts move to the parameters' device."""

    def __init__(self, step: Callable[[Batch], Metrics], optimizer: torch.optim.Optimizer, warmup: int = 3):
        self.step, self.warmup, self.calls = step, warmup, 0
        for group in optimizer.param_groups:
            group["capturable"] = True
            for p in group["params"]:
                state = optimizer.state.get(p, {})
                if "step" in state:  # a resumed run's Adam state
                    state["step"] = state["step"].to(p.device)
        self.graph: torch.cuda.CUDAGraph | None = None
        self.static_batch: Batch | None = None
        self.static_out: Metrics = {}

    def __call__(self, batch: Batch) -> Metrics:
        self.calls += 1
        if self.calls <= self.warmup:
            side = torch.cuda.Stream()
            side.wait_stream(torch.cuda.current_stream())
            with torch.cuda.stream(side):
                out = self.step(batch)
            torch.cuda.current_stream().wait_stream(side)
            return out
        if self.graph is None:  # capture records the kernels without running them; the replay below runs them
            self.static_batch = Batch(*(t.clone() for t in batch))
            self.graph = torch.cuda.CUDAGraph()
            with torch.cuda.graph(self.graph):
                self.static_out = self.step(self.static_batch)
        for static, new in zip(self.static_batch, batch, strict=True):
            static.copy_(new)
        self.graph.replay()
        return self.static_out
