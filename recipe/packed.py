"""Packed runs: K runs that share one computation graph, trained as one task.

Runs pack when they differ only in seed, alpha and expectile (`pack_key`). Each member is built
exactly as `train()` builds a run alone (its own seed for initialisation and its own generator for
sampling), then the members' parameters are stacked along a leading member dimension [K, ...] and
one update is `vmap` of `Agent.forward` over that dimension: the batched matmuls of every member
run as one. Nothing mixes members: one Adam over the stacked tensors is elementwise, so each
member's optimizer state is its own slice, and the gradient of the summed loss is each member's
own gradient. A member that diverges leaves the pack (its slices are dropped); the others go on
untouched. Every member's RunResult is what `train(cfg)` returns for it alone, up to float
rounding of the batched kernels (tests/test_packed.py).

Only offline runs pack; other configs get a key of their own and train alone. Live tracking
(`tracking=tensorboard`) does not keep a run out of a pack: each member logs its own rows to its
own TensorBoard run, the one it would write alone (recipe.tracking.run_logdir), until it leaves.
"""

from __future__ import annotations

import shutil
import time
from pathlib import Path

import torch
from tqdm import tqdm

from recipe.agent import NETWORKS, Agent, Metrics, Updates
from recipe.batch import Batch
from recipe.checkpoints import (
    checkpoint_every,
    full_disk,
    load_pack_checkpoint,
    pack_checkpoint_path,
    save_pack_checkpoint,
)
from recipe.config import EXECUTION_FIELDS, TRACKING_FIELDS, RunConfig, flagged
from recipe.data.offline import OfflineData
from recipe.device import resolve_device
from recipe.evaluate import EvalEnvs
from recipe.flat import flatten
from recipe.loop import Member, Trainee, run_loop
from recipe.machine import run_threads
from recipe.optim import build_optimizer
from recipe.options import AXES, VALUE_LEARNING
from recipe.run import RunResult, open_run, run_provenance, score_key
from recipe.tracking import open_tracker
from recipe.train import train

# What may differ between the members of one pack: the seed, and fields declared per_member
# (alpha, expectile, an option's per_member params), which the options hold as per-member tensors.
MEMBER_FIELDS = ("seed", *flagged("per_member"))


def pack_key(cfg: RunConfig) -> tuple:
    """Configs with equal keys can train as one packed task."""
    own_draws = not all(registry[getattr(cfg, axis)].packs for axis, registry in AXES.items())
    if cfg.mode != "offline" or cfg.policy_every or own_draws or cfg.critic_optimizer != "adam":
        return ("alone", cfg.run_id())  # online runs, policy snapshots, own draws, two optimizers: per run
    shared = {k: v for k, v in cfg.active().items() if k not in MEMBER_FIELDS}
    shared.update({k: getattr(cfg, k) for k in sorted(EXECUTION_FIELDS - TRACKING_FIELDS)})
    return tuple(sorted(shared.items()))


class PackedAgent(Updates):
    """K agents of one structure trained as one (see the module docstring). `agents[k]` stays a
    usable Agent whose parameters are views of member k's slice (evaluation, results)."""

    members_axis = True

    def __init__(self, agents: list[Agent]):
        self.agents = agents
        self.template = agents[0]  # the structure functional_call runs; any member would do
        self.cfg = self.template.cfg
        self.params = {
            name: torch.stack([a.get_parameter(name).detach() for a in agents]).requires_grad_(p.requires_grad)
            for name, p in self.template.named_parameters()
        }
        self.buffers = {name: torch.stack([a.get_buffer(name) for a in agents]) for name, _ in self.template.named_buffers()}
        self.max_grad_norm = self.template.max_grad_norm
        self._flatten()

    def _flatten(self) -> None:
        """The stacked parameters into flat buffers, network by network as Agent's (recipe.flat)."""
        self.members = len(self.agents)
        self.flats = [flatten(net, group) for net, group in self._groups().items() if group]
        self.optimizer = build_optimizer(self.cfg, self.flats)
        self._bind_views()

    def _groups(self) -> dict[str, list[torch.Tensor]]:
        """The trainable stacked tensors per network (actor.*, critic.*, value.*), as Agent.build_flats."""
        return {net: [p for n, p in self.params.items() if n.startswith(f"{net}.") and p.requires_grad] for net in NETWORKS}

    def trainable_parameters(self) -> list[torch.Tensor]:
        return [p for p in self.params.values() if p.requires_grad]

    def _bind_views(self) -> None:
        for k, agent in enumerate(self.agents):
            for name, stacked in self.params.items():
                agent.get_parameter(name).data = stacked.data[k]
            for name, stacked in self.buffers.items():
                agent.get_buffer(name).data = stacked[k]
        # Polyak pairs by name: target_critic.* <- critic.*, value.target_v.* <- value.v.* (OMIGA's V).
        target = [n for n in self.params if n.startswith("target_critic.") or ".target_" in n]
        self.polyak_pairs = ([self.params[n] for n in target], [self.params[n.replace("target_", "", 1)] for n in target])

    def _member_forward(self, params: dict, buffers: dict, batch: Batch) -> tuple[torch.Tensor, Metrics]:
        return torch.func.functional_call(self.template, (params, buffers), (batch,))

    def forward(self, params: dict, buffers: dict, batch: Batch) -> tuple[torch.Tensor, Metrics]:
        """Every member's summed loss [K] and metrics (each [K]); batch fields are [K, B, ...]."""
        return torch.func.vmap(self._member_forward, randomness="error")(params, buffers, batch)

    def loss_inputs(self, batch: Batch) -> tuple:
        return (self.params, self.buffers, batch)

    def keep(self, members: list[int]) -> None:
        """Only these members go on (the others diverged): their rows of parameters, buffers and
        Adam state move into new, smaller stacks. The dropped agents keep their last parameters."""
        index = torch.tensor(members, device=next(iter(self.params.values())).device)
        state = self.optimizer_state()  # per tensor [K, ...]; Adam's step count is one scalar for all (they step together)
        state["state"] = {i: {k: v if k == "step" else v[index] for k, v in s.items()} for i, s in state["state"].items()}
        for agent in self.agents:  # the dropped agents' views into the old buffers become their own tensors
            for p in agent.parameters():
                p.data = p.data.clone()
        self.params = {n: p.detach()[index].requires_grad_(p.requires_grad) for n, p in self.params.items()}
        self.buffers = {n: b[index] for n, b in self.buffers.items()}
        self.agents = [self.agents[k] for k in members]
        self.template = self.agents[0]
        self.cfg = self.template.cfg
        self._flatten()
        self.load_optimizer(state)
        self._loss_fn, self._graphed = None, None  # new shapes: compile and capture again


def sample_members(data: OfflineData, generators: list[torch.Generator], sequences: int, length: int) -> Batch:
    """Each member's batch, stacked [K, B, ...] (OfflineData.sample_members: the one sampler)."""
    return data.sample_members(generators, sequences, length)


def refuse_unowned_member_values(learner: PackedAgent, members: list[Member], data: OfflineData) -> None:
    """Refuse a pack whose members would not train as they do alone: a per_member param an option
    keeps as a Python value (a float read in `build`, or `self.cfg.x` in a loss) is the template's,
    member 0's, for every member of the pack, while each is stored under its own run id. Checked
    where the members differ in such a field: the pack's first losses and metrics, on a batch drawn
    from copies of the members' streams, against each member's own forward on its own batch."""
    members = [m for m in members if m.status == "ok"]  # the stacks' rows (a resumed pack's diverged members left it)
    differ = [f for f in MEMBER_FIELDS if f != "seed" and len({getattr(m.cfg, f) for m in members}) > 1]
    if not differ:
        return
    cfg = members[0].cfg
    copies = [torch.Generator(device=m.generator.device) for m in members]
    for copy, m in zip(copies, members, strict=True):
        copy.set_state(m.generator.get_state())
    batch = sample_members(data, copies, cfg.batch_sequences, cfg.sequence_length)
    rtol = 1e-5 if cfg.precision == "fp32" else 1e-2  # fp32 CPU packs equal their runs alone bit for bit
    with torch.no_grad():
        total, metrics = learner.forward(*learner.loss_inputs(batch))
        for k, m in enumerate(members):
            own_total, own = m.agent.forward(Batch(*(field[k] for field in batch)))
            packed_values = {"loss": total[k], **{name: v[k] for name, v in metrics.items()}}
            for name, alone in {"loss": own_total, **own}.items():
                if not torch.allclose(packed_values[name], alone, rtol=rtol, atol=1e-8, equal_nan=True):
                    owners = [
                        f"{axis}={getattr(cfg, axis)}"
                        for axis, registry in AXES.items()
                        if set(differ) & (set(registry[getattr(cfg, axis)].owned()) | set(registry[getattr(cfg, axis)].reads))
                    ]
                    raise ValueError(
                        f"pack refused: member {k} ({m.cfg.run_id()}) would not train as it does alone ({name} "
                        f"{float(packed_values[name]):.6g} in the pack, {float(alone):.6g} alone). The members differ in "
                        f"{', '.join(f'{f}={[getattr(x.cfg, f) for x in members]}' for f in differ)}, read by "
                        f"{', '.join(owners) or 'no chosen option'}: an option holds a per_member param as a tensor buffer "
                        "(register_buffer, as recipe/value/iql.py's expectile), which the pack stacks per member; a Python "
                        "value is the first member's for all. Or declare the option `packs = False`."
                    )


class _Pack(Trainee):
    """K members updated as one PackedAgent, offline (the loop is recipe.loop's, as for a run alone)."""

    def __init__(self, members: list[Member], data: OfflineData, envs: EvalEnvs, reference: str | None):
        self.members, self.data, self.eval_envs, self.reference = members, data, envs, reference
        self.device = data.obs.device
        self.learner = PackedAgent([m.agent for m in members])
        self.step = 0

    def sample(self, phase: str, active: list[Member]) -> Batch:
        cfg = active[0].cfg
        return sample_members(self.data, [m.generator for m in active], cfg.batch_sequences, cfg.sequence_length)

    def drop(self, going: list[int]) -> None:
        self.learner.keep(going)

    def save(self, path: Path, phase: str) -> None:
        save_pack_checkpoint(path, self.checkpoint(phase))

    def checkpoint(self, phase: str) -> dict:
        packed = self.learner
        return {
            "run_ids": [m.cfg.run_id() for m in self.members],
            "step": self.step,
            # a member that left the pack keeps its last parameters (as RunResult.agent) in its own entry
            "members": [
                {
                    "rows": m.rows,
                    "status": m.status,
                    "generator": m.generator.get_state(),
                    "agent": m.agent.state_dict() if m.status != "ok" else None,
                }
                for m in self.members
            ],
            "params": {n: p.detach() for n, p in packed.params.items()},
            "buffers": packed.buffers,
            "optimizer": packed.optimizer_state(),  # per tensor, so that it splits by member
        }

    def restore(self, payload: dict) -> None:
        packed, members = self.learner, self.members
        ids = [m.cfg.run_id() for m in members]
        if payload["run_ids"] != ids:
            raise ValueError(f"pack checkpoint belongs to runs {payload['run_ids']}, not {ids}")
        for m, saved in zip(members, payload["members"], strict=True):
            m.rows, m.status = list(saved["rows"]), saved["status"]
            m.generator.set_state(saved["generator"])
            if saved["agent"] is not None:
                m.agent.load_state_dict(saved["agent"])
        going = [i for i, m in enumerate(members) if m.status == "ok"]
        if going and len(going) < len(members):
            packed.keep(going)
        with torch.no_grad():
            for name, p in packed.params.items():
                p.copy_(payload["params"][name])  # through the agents' views too
            for name, b in packed.buffers.items():
                b.copy_(payload["buffers"][name])
        packed.load_optimizer(payload["optimizer"])
        self.step = packed.updates = int(payload["step"])


def train_packed(
    configs: list[RunConfig],
    progress: bool = False,
    *,
    data: OfflineData | None = None,
    stop_at: int | None = None,
    cores: int | None = None,
) -> list[RunResult]:
    """Train `configs` (equal pack_key) as one packed task; one RunResult per config, in order,
    each as `train(cfg)` would return it, resuming from the pack's checkpoint as `train` does.
    `stop_at`: stop the members still training as `interrupted` at the first checkpoint at or after it.
    `cores`: as for `train` (a pack's threads follow one member's size)."""
    keys = {pack_key(c) for c in configs}
    if len(keys) != 1:
        raise ValueError("train_packed: the configs differ in more than seed, alpha and expectile (see pack_key)")
    if len(configs) == 1 or next(iter(keys))[0] == "alone":
        return [train(cfg, data=data, progress=progress, stop_at=stop_at, cores=cores) for cfg in configs]
    with run_threads(configs[0], cores):
        return _train_packed(configs, progress, data, stop_at)


def _train_packed(configs: list[RunConfig], progress: bool, data: OfflineData | None, stop_at: int | None) -> list[RunResult]:
    started = time.perf_counter()
    cfg0 = configs[0]
    device = resolve_device(cfg0.device)
    task, data = open_run(cfg0, data)
    reference = score_key(task, data)
    data = VALUE_LEARNING[cfg0.value_learning].prepare(data.to(device), cfg0)  # as train() prepares it for a run alone
    members = []
    for cfg in configs:
        with torch.random.fork_rng(devices=[device] if device.type == "cuda" else []):
            torch.manual_seed(cfg.seed)  # initialised exactly as train() initialises the run alone
            agent = Agent(cfg, task.spec).to(device)
            agent.fit(data)
            members.append(Member(cfg, agent, torch.Generator(device=device).manual_seed(cfg.seed)))
    envs = EvalEnvs(task.make_env)  # one copy per episode of the members' evaluations, kept between them
    envs.take(len(configs) * cfg0.eval_episodes)
    pack = _Pack(members, data, envs, reference)
    ckpt = pack_checkpoint_path(configs)
    payload = load_pack_checkpoint(ckpt, device, pack.learner.optimizer.state_dict()["param_groups"])
    if payload is not None:
        pack.restore(payload)
    start = pack.step
    desc = f"{cfg0.task} pack of {len(configs)}"
    bar = tqdm(total=cfg0.num_updates, initial=start, disable=not progress, leave=False, unit="upd", desc=desc)
    try:
        refuse_unowned_member_values(pack.learner, members, data)  # fails the members with the reason
        for m in members:  # live curves (tracking=tensorboard): each member its own run, where it would log alone
            m.tracker = open_tracker(m.cfg) if m.status == "ok" else None
        run_loop(pack, "offline", cfg0.num_updates, bar, ckpt, checkpoint_every(cfg0), stop_at)
    except Exception as exc:  # a crash fails the members still training; finished ones keep their status
        if full_disk(exc):
            raise
        for m in members:
            if m.status == "ok":
                m.status, m.error = "failed", f"{type(exc).__name__}: {exc}"
    finally:
        bar.close()
        envs.close()
        for m in members:  # at the end, on a crash too (one that left the pack stopped logging then)
            if m.tracker is not None:
                m.tracker.close()
                m.tracker = None
    if ckpt and ckpt.exists() and all(m.status in ("ok", "diverged") for m in members):
        shutil.rmtree(ckpt)  # finished: the rows hold it (a failed or interrupted pack resumes from it)
    prov = run_provenance(task, data)
    seconds = time.perf_counter() - started
    return [
        RunResult(m.cfg, m.status, m.rows, prov, m.error, agent=m.agent, wall_seconds=seconds, pack_size=len(configs), resumed_from=start)
        for m in members
    ]
