"""RunConfig: one run of the study, frozen, flat and typed.

Every option is checked when the config is built: a design axis against its registry
(recipe/options.py: the option files of recipe/decompose/, value/, extract/, normalize/), the rest
as Literals, so a wrong value is refused with the field name and the allowed values. Defaults are
layered: the global defaults below (the paper's sizes), then the task's own (`recipe.tasks`: an
environment task's study size, unless paper_scale), then the chosen decomposition's normalization
(the paper's recipe), then what the user passed. `run_id()` hashes only the options that apply
(an option declares the fields only it reads), so an expectile given to a TD run cannot make a
second copy of the same run.
"""

from __future__ import annotations

import difflib
import functools
import hashlib
import json
import weakref
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, TypeAdapter, ValidationError, create_model, model_validator

from recipe.options import ALL, AXES, DECOMPOSITIONS, EXTRACTIONS, NORMALIZATIONS, STABILIZERS, VALUE_LEARNING, params
from recipe.tasks import task_names, with_task_defaults

Decomposition = Annotated[str, AfterValidator(DECOMPOSITIONS.check)]
ValueLearning = Annotated[str, AfterValidator(VALUE_LEARNING.check)]
Extraction = Annotated[str, AfterValidator(EXTRACTIONS.check)]
Normalization = Annotated[str, AfterValidator(NORMALIZATIONS.check)]
Stabilizer = Annotated[str, AfterValidator(STABILIZERS.check)]
Device = Literal["cpu", "cuda", "auto"]
Mode = Literal["offline", "online", "offline_to_online"]
Precision = Literal["fp32", "bf16"]

# Each field declares its role once, as flags in its json_schema_extra (the lists below are derived
# from them, after RunConfig is built): `execution` (how a run is executed, not what it computes:
# left out of run_id), `tracking` (an execution field a pack's members need not share), `size` (what
# a task's defaults may set below the paper's; paper_scale keeps the paper's), `structure` (what
# sets an update's shape: pack: auto measures once per structure), `applies` (the field is read only
# where another field takes one of the values named: left out of run_id otherwise), and the
# options' `tunable`, `per_member`, `shared` (recipe.options.Param).
EXECUTION = {"execution": True}
TRACKING = {"execution": True, "tracking": True}
SIZE = {"size": True, "structure": True}
STRUCTURE = {"structure": True}
ONLINE = {"applies": {"mode": ["online", "offline_to_online"]}}
SGD_CRITIC = {"applies": {"critic_optimizer": ["sgd"]}}
# The fields run_id always hashes (every field as of 2026-12-14). A field added since enters the
# hash only when set away from its default, so adding an option keeps every run_id, and every
# results store, valid; a run that uses the new option gets a new id. Never edit this set.
RUN_ID_FIELDS = frozenset(
    {
        "alpha", "awr_max_weight", "batch_sequences", "buffer_capacity", "checkpoint_dir", "checkpoint_every", "compile",
        "critic_heads", "critic_layernorm", "cuda_graphs", "dataset", "decomposition", "device", "discount",
        "divergence_bound", "env_steps_per_update", "eval_episodes", "eval_every", "expectile", "exploration_noise",
        "extraction", "freeze_mixer", "hidden_dim", "hidden_layers", "hypernet_hidden_dim", "learning_starts",
        "log_every", "lr", "mixer_embed_dim", "mode", "normalization", "num_updates", "online_updates", "policy_dir",
        "policy_every", "polyak", "precision", "seed", "sequence_length", "task", "value_learning",
    }
)  # fmt: skip


SHARED_PARAM = {"shared": True, "tunable": True, "per_member": True}  # a field several options read (an option's `reads`)


class _RunConfig(BaseModel):
    """The fields of RunConfig that are not an option's own (those come from the options' params)."""

    # allow_inf_nan=False: alpha=inf or lr=nan is refused naming the field, like any other bad value
    model_config = ConfigDict(frozen=True, extra="forbid", use_attribute_docstrings=True, allow_inf_nan=False)

    # --- what is learned from what
    task: str = Field(
        "two_step_game",
        description=f"Task name: {', '.join(task_names())}. Each task brings its own defaults (`recipe train --help` lists them).",
    )
    paper_scale: bool = False
    """false: the task's size defaults apply (environment tasks: the study size, 2 x 64 networks (2ant:
    2 x 128), batches of 8 x 10, mixer 16 / hypernetworks 64); true: the paper's sizes, the global
    defaults (4 x 512, 32 x 20, 32 / 128). Sizes given explicitly win either way. Not part of run_id
    (the sizes it resolves to are)."""
    dataset: str = Field("", json_schema_extra={"applies": {"mode": ["offline", "offline_to_online"]}})
    """Dataset of the task; empty = the task's default dataset."""
    dataset_size: int = Field(0, ge=0)
    """Transitions of a built tier: 0 = its full size (about 1M for MA-MuJoCo); N = the first whole
    episodes reaching N (a replay tier: each policy's share shrunk alike), built and cached apart."""
    seed: int = Field(0, ge=0, lt=2**63)  # stored as int64
    """Seed of network initialisation, batch sampling, exploration and evaluation."""
    layout: str = "auto"
    """Environment layout: auto (the one the dataset was recorded in: `recipe env info TASK` lists
    a task's layouts), or a layout's name, e.g. omiga for the paper's MA-MuJoCo data."""
    mode: Mode = "offline"
    """offline (dataset only); online (environment interaction into a replay buffer);
    offline_to_online (num_updates offline, then online_updates on purely online rollouts)."""

    # --- the three design axes (plus normalization)
    decomposition: Decomposition = Field("mix", json_schema_extra=STRUCTURE)
    """Value decomposition (recipe/decompose/): cen (centralized critic), mix (QMIX hypernetwork mixer), vdn, dec, ..."""
    value_learning: ValueLearning = "td"
    """Bellman target (recipe/value/): td (policy action at s'), sarsa (dataset action at s'), iql (expectile V), td3 (TD, smoothed), ..."""
    extraction: Extraction = "brac"
    """Policy extraction (recipe/extract/): brac (Q + alpha * behaviour cloning), awr (exp(alpha * A) weighted BC), ..."""
    alpha: float = Field(1.0, ge=0.0, json_schema_extra=SHARED_PARAM)
    """BRAC: weight of the behaviour-cloning term. AWR: inverse temperature on the advantage.
    MAC-Flow: weight of the distillation into the one-step actor (the authors': 1, discrete 3).
    In the run id only where the extraction reads it (an option's `reads`)."""
    normalization: Normalization = "svn"
    """Value-scale remedy (recipe/normalize/): none; actor (actor-side remedy); svn_only (SVN on the
    critic alone); svn (SVN plus the actor-side remedy), ... Default: the decomposition's own (svn for
    mix, actor otherwise)."""

    # --- optimisation
    num_updates: int = Field(500_000, ge=1)
    """Number of gradient updates."""
    batch_sequences: int = Field(32, ge=1, json_schema_extra=SIZE)
    """Sequences per batch (the paper's code: 32)."""
    sequence_length: int = Field(20, ge=1, json_schema_extra=SIZE)
    """Consecutive transitions per sequence (the paper's code: 20)."""
    lr: float = Field(3e-4, gt=0.0)
    """Adam learning rate of actor, critic, mixer and V (critic_optimizer=sgd: of actor and V)."""
    critic_optimizer: Literal["adam", "sgd"] = "adam"
    """Optimizer of the critic and mixer: adam (the paper's, as for the actor and V), or sgd with
    momentum, under which the loss's scale reaches the step (SVN acts; Adam cancels a slow scale)."""
    critic_lr: float = Field(0.0, ge=0.0, json_schema_extra=SGD_CRITIC)
    """Learning rate of the critic under critic_optimizer=sgd (0: lr)."""
    critic_momentum: float = Field(0.9, ge=0.0, lt=1.0, json_schema_extra=SGD_CRITIC)
    """Momentum of the critic's SGD (applies only to critic_optimizer=sgd)."""
    discount: float = Field(0.99, ge=0.0, le=1.0)
    """Discount gamma."""
    polyak: float = Field(0.005, gt=0.0, le=1.0)
    """Polyak coefficient of the target critic and mixer."""
    actor_every: int = Field(1, ge=1)
    """The actor is stepped every N updates, the critic every update (TD3's delayed policy updates: 2)."""

    # --- online interaction (modes online and offline_to_online)
    online_updates: int = Field(500_000, ge=1, json_schema_extra={"applies": {"mode": ["offline_to_online"]}})
    """Updates of the online phase of offline_to_online (the paper: 500K)."""
    env_steps_per_update: int = Field(1, ge=1, json_schema_extra=ONLINE)
    """Environment steps collected before each online update."""
    learning_starts: int = Field(1000, ge=0, json_schema_extra=ONLINE)
    """Environment steps collected before the first online update (random actions in mode=online)."""
    exploration_noise: float = Field(0.1, ge=0.0, json_schema_extra=ONLINE)
    """Gaussian std on continuous actions in [-1, 1]; epsilon of a random legal action if discrete."""
    buffer_capacity: int = Field(1_000_000, ge=1, json_schema_extra=ONLINE)
    """Replay buffer size of online training (the oldest transitions are overwritten)."""

    # --- networks
    hidden_dim: int = Field(512, ge=1, json_schema_extra=SIZE)
    """Width of actor and critic hidden layers (paper: 512)."""
    hidden_layers: int = Field(4, ge=1, json_schema_extra=SIZE)
    """Hidden layers of actor and critic (paper: 4)."""
    critic_heads: int = Field(2, ge=1, json_schema_extra=STRUCTURE)
    """Ensemble heads of the critic; targets take their minimum (paper: 2)."""
    critic_layernorm: bool = Field(True, json_schema_extra=STRUCTURE)
    """LayerNorm on every critic layer (paper: yes)."""
    mixer_embed_dim: int = Field(32, ge=1, json_schema_extra=SIZE)
    """Mixer embedding width (paper: 32; applies only to mix)."""
    hypernet_hidden_dim: int = Field(128, ge=1, json_schema_extra=SIZE)
    """Hidden width of the mixer's hypernetworks (paper: 128; applies only to mix)."""
    mixer_stabilizer: Stabilizer = Field("none", json_schema_extra=STRUCTURE)
    """Mixer stabilizer (recipe/stabilize/; applies only to mix): none (the paper's mixer),
    state_norm (standardised state into the hypernetworks), convex (mixing weights on the simplex:
    gain <= 1), gain_penalty (the squared excess of the mixer's gain over mixer_gain_bound)."""
    freeze_mixer: bool = False
    """Keep the mixer's hypernetworks at their initialization (applies only to mix): the paper's
    public code, by default, gives its mixer no trainable parameters; this asks whether it matters."""

    # --- arithmetic and execution (compile and cuda_graphs change speed, not what is computed)
    precision: Precision = Field("fp32", json_schema_extra=STRUCTURE)
    """fp32; or bf16: the hidden layers' matmuls under bfloat16 autocast, while parameters, Adam, the
    output layers (Q, V, actions), the mixer and the losses stay fp32. Part of run_id (it changes the
    numbers). Slower than fp32 on a CPU without bf16 units (docs/speed.md)."""
    compile: bool = Field(False, json_schema_extra={**EXECUTION, **STRUCTURE})
    """torch.compile the loss computation (forward and backward); falls back to eager if compiling fails.
    Faster per update after seconds of compiling (less with a warm compile cache): it pays for long
    runs (docs/speed.md has the figures per CPU)."""
    cuda_graphs: bool = Field(False, json_schema_extra=EXECUTION)
    """On a CUDA device, capture the whole update (losses, backward, Adam, Polyak) as one CUDA graph
    and replay it; ignored on the CPU."""

    # --- logging, evaluation, divergence
    log_every: int = Field(1000, ge=1)
    """Diagnostics row every N updates (the only host synchronisation of the loop)."""
    eval_every: int = Field(50_000, ge=1)
    """Evaluation in the task's environment every N updates (and at the end)."""
    eval_episodes: int = Field(10, ge=1)
    """Episodes per evaluation."""
    divergence_bound: float = Field(1e8, gt=0.0)
    """A run whose max |Q_tot| passes this bound, or whose loss is not finite, ends as diverged."""
    device: Device = Field("auto", json_schema_extra={**EXECUTION, **STRUCTURE})
    """cpu, cuda, or auto (cuda when available)."""
    checkpoint_every: int = Field(0, ge=0)
    """Save a resumable checkpoint every N updates (0: never)."""
    checkpoint_dir: str = Field("", json_schema_extra=EXECUTION)
    """Folder of checkpoints (<run_id>.pt); a run resumes from its checkpoint there (a sweep's
    default: <results>/.checkpoints)."""
    checkpoint_interval: int = Field(-1, ge=-1, json_schema_extra=EXECUTION)
    """How often a run whose checkpoint_every is 0 checkpoints into checkpoint_dir: -1 (auto) every
    10% of its updates when it has at least 20,000, else never; 0 never; N every N updates. An
    execution setting: not part of run_id, so turning it on keeps every stored run's id."""
    policy_every: int = Field(0, ge=0, json_schema_extra=EXECUTION)
    """Save the actor as a behaviour policy (policy_dir/actor_<step>.pt) every N updates (0: never)."""
    policy_dir: str = Field("", json_schema_extra=EXECUTION)
    """Folder of saved behaviour policies."""
    tracking: Literal["none", "tensorboard", "wandb"] = Field("none", json_schema_extra=TRACKING)
    """Live curves while a run trains (the Parquet store stays the record): tensorboard writes each
    logged row to TensorBoard event files under tracking_dir (`tensorboard --logdir DIR`); wandb logs
    it to a Weights & Biases run (offline unless W&B is configured: `wandb sync` uploads it later)."""
    tracking_dir: str = Field("", json_schema_extra=TRACKING)
    """Root of the live logs (default ./tensorboard or ./wandb; a sweep's: <results>/tensorboard or
    <results>/wandb). TensorBoard: <root>/<task>/<dataset>/<design cell>/seed<seed>-<run_id>, so it
    groups runs by cell; W&B: its own run folders under <root>/wandb."""
    tracking_project: str = Field("", json_schema_extra=EXECUTION)
    """The W&B project (default: a sweep's study name; a run alone's `marl-recipe`)."""

    @model_validator(mode="before")
    @classmethod
    def _layer_defaults(cls, data: Any) -> Any:
        if not isinstance(data, dict):
            return data
        unknown = [k for k in data if k not in cls.model_fields]
        if unknown:
            msgs = []
            for key in unknown:
                close = difflib.get_close_matches(key, list(cls.model_fields), n=1)
                msgs.append(f"unknown config key '{key}'" + (f" (did you mean '{close[0]}'?)" if close else ""))
            raise ValueError("; ".join(msgs) + "; `recipe train --help` lists the keys")
        paper_sizes = _is_true(data.get("paper_scale", False))  # the task's size defaults give way to the paper's
        merged = with_task_defaults(data, data.get("task", cls.model_fields["task"].default), SIZE_FIELDS if paper_sizes else ())
        decomposition = merged.get("decomposition", cls.model_fields["decomposition"].default)
        if "normalization" not in merged and (normalization := default_normalization(decomposition)) is not None:
            merged["normalization"] = normalization
        for key in _unread_shared({axis: merged.get(axis, cls.model_fields[axis].default) for axis in ALL}):
            merged.pop(key, None)  # no chosen option reads it: its default, so one run, not one per value
        return merged

    @model_validator(mode="after")
    def _compatible(self) -> RunConfig:
        for axis, registry in AXES.items():  # an option may need others (OMIGA's policy needs its values)
            reason = registry.declared(getattr(self, axis)).incompatible(self)
            if reason:
                raise ValueError(f"{axis}: {reason}")
        return self

    def active(self) -> dict[str, Any]:
        """The options that change what the run computes (inapplicable ones dropped)."""
        return dict(_active(self))

    def run_id(self) -> str:
        """The hash of what the run computes (`active`), once per config: a command asks it many
        times per run (plan, status and resume of a large study)."""
        found = _IDS.get(self)
        if found is None:
            found = _IDS[self] = _digest(_blob(_active(self)))
        return found

    def executing(self, **settings: Any) -> RunConfig:
        """This run with execution settings changed (where it checkpoints or logs): the same run, so
        its id is carried over, not hashed again (a sweep's driver gives every run its folder)."""
        for key in settings:
            if key not in EXECUTION_FIELDS:
                raise ValueError(f"executing: '{key}' is not an execution setting (it changes what the run computes)")
        cfg = self.model_copy(update=settings)
        _IDS[cfg] = self.run_id()
        return cfg

    def with_seeds(self, seeds: list[int]) -> list[RunConfig]:
        """This config at each of `seeds` (ints in [0, 2**63): no other check reads a seed), each
        with its run id: what the run computes differs from this one's in the seed alone."""
        marker = -(2**70)  # no seed is this: where it stands in the blob, each seed goes
        before, after = _blob({**_active(self), "seed": marker}).split(f'"seed":{marker}')
        out = []
        for seed in seeds:
            cfg = self.model_copy(update={"seed": seed})
            _IDS[cfg] = _digest(f'{before}"seed":{seed}{after}')
            out.append(cfg)
        return out

    @property
    def batch_size(self) -> int:
        return self.batch_sequences * self.sequence_length


# run ids by config (keyed by its frozen values) while it lives: a million-run plan holds no config
_IDS: weakref.WeakKeyDictionary[RunConfig, str] = weakref.WeakKeyDictionary()


def _blob(computes: dict[str, Any]) -> str:
    return json.dumps(computes, sort_keys=True, separators=(",", ":"))


def _digest(blob: str) -> str:
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


@functools.lru_cache(maxsize=4096)  # a command asks it of a run in turns (its id, then its axes): a few thousand suffice
def _active(cfg: RunConfig) -> dict[str, Any]:
    """RunConfig.active, once per config (plan, status and resume ask it per run; callers get a copy)."""
    model = type(cfg)
    drop, defaults = _inactive(model, tuple(getattr(cfg, a) for a in ALL), tuple(getattr(cfg, o) for o in _APPLIES_ON))
    values = {k: v for k, v in cfg.model_dump().items() if k not in drop}
    values.update(defaults)
    for key in [k for k in values if k not in RUN_ID_FIELDS]:  # newer options, at what runs did before them
        if values[key] == stored_as(key, model):
            values.pop(key)
    return values


def active_values(cfg: RunConfig, keys: list[str], absent: Any = None) -> list[Any]:
    """`[cfg.active().get(key, absent) for key in keys]` without building the whole dict (a plan shows each run's axes)."""
    model = type(cfg)
    drop, defaults = _inactive(model, tuple(getattr(cfg, a) for a in ALL), tuple(getattr(cfg, o) for o in _APPLIES_ON))
    out = []
    for key in keys:
        if key in defaults:
            value = defaults[key]
        elif key in drop or key not in model.model_fields:
            value = absent
        else:
            value = getattr(cfg, key)
        out.append(absent if value is not absent and key not in RUN_ID_FIELDS and value == stored_as(key, model) else value)
    return out


@functools.lru_cache(maxsize=4096)
def _inactive(model: type[RunConfig], choices: tuple, applies_on: tuple) -> tuple[frozenset[str], dict[str, Any]]:
    """What a config with these axis choices (and values of the fields APPLIES reads) leaves out of
    what it computes: the fields to drop, and the shared fields no chosen option reads, at their default."""
    chosen = dict(zip(ALL, choices, strict=True))
    unchosen = set()
    for axis, registry in ALL.items():  # an option's own fields apply only when it is chosen
        unchosen |= set(registry.owned()) - set(registry.declared(chosen[axis]).owned())
    unread = {key: model.model_fields[key].default for key in _unread_shared(chosen)}  # as if left at its default
    never = set(EXECUTION_FIELDS) | {"paper_scale"}  # how the sizes were chosen, not what runs: the resolved sizes are hashed
    on = dict(zip(_APPLIES_ON, applies_on, strict=True))
    for key, applies in APPLIES.items():  # a field read only where another takes certain values (mode, critic_optimizer)
        if not all(on[other] in allowed for other, allowed in applies.items()):
            never.add(key)
    return frozenset((unchosen - set(unread)) | never), {k: v for k, v in unread.items() if k not in never}


def unread_fields(cfg: RunConfig, given) -> dict[str, str]:
    """The fields among `given` (what a user set) that this run does not read, as its chosen options
    and mode leave them out of what it computes, each with who would read it."""
    out: dict[str, str] = {}
    for axis, registry in ALL.items():
        own = registry.declared(getattr(cfg, axis)).owned()
        for field in set(given) & registry.owned() - set(own):
            out[field] = " or ".join(f"{axis}={o.name}" for o in registry.options() if field in o.owned())
    for field in set(given) & _unread_shared({axis: getattr(cfg, axis) for axis in ALL}):
        out[field] = " or ".join(f"{axis}={o.name}" for axis, r in ALL.items() for o in r.options() if field in o.reads)
    for field, applies in APPLIES.items():
        if field in given and not all(getattr(cfg, other) in allowed for other, allowed in applies.items()):
            out[field] = " and ".join(f"{other}={' or '.join(allowed)}" for other, allowed in applies.items())
    return out


def _unread_shared(choices: dict[str, str]) -> set[str]:
    """The shared fields (alpha) that none of the chosen options (axis -> name) `reads`; none if a
    name is not registered (its axis's own check refuses it)."""
    if not all(name in ALL[axis] for axis, name in choices.items()):
        return set()
    return set(flagged("shared")) - {key for axis, name in choices.items() for key in ALL[axis].declared(name).reads}


def _option_fields() -> dict[str, Any]:
    """Every registered option's params as RunConfig fields (recipe.options.Param)."""
    fields = {}
    for name, (p, owners) in params().items():
        if name in _RunConfig.model_fields:
            raise TypeError(f"{owners[0]}: its param '{name}' is already a RunConfig field")
        extra = {"tunable": p.tunable, "per_member": p.per_member, "stored_as": p.stored_as}
        doc = f"{p.doc} Applies only to {' and '.join(owners)}."
        kind = Literal[p.choices] if p.choices else type(p.default)
        fields[name] = (kind, Field(p.default, ge=p.ge, gt=p.gt, le=p.le, lt=p.lt, description=doc, json_schema_extra=extra))
    return fields


RunConfig = create_model("RunConfig", __base__=_RunConfig, __module__=__name__, __doc__="One run of the study.", **_option_fields())


@functools.cache  # RunConfig's fields are fixed once it is built
def flagged(flag: str) -> tuple[str, ...]:
    """RunConfig's fields flagged with a role (see EXECUTION above), in field order: `tunable`
    (figures select over them), `per_member` (they may differ inside one pack), `shared` (several
    options read them), `execution`, `tracking`, `size`, `structure`."""
    return tuple(n for n, f in RunConfig.model_fields.items() if isinstance(f.json_schema_extra, dict) and f.json_schema_extra.get(flag))


EXECUTION_FIELDS = frozenset(flagged("execution"))
TRACKING_FIELDS = frozenset(flagged("tracking"))
SIZE_FIELDS = flagged("size")
STRUCTURE_FIELDS = flagged("structure")
APPLIES: dict[str, dict[str, list]] = {  # field -> {other field: the values under which it is read}
    n: extra["applies"] for n, f in RunConfig.model_fields.items() if "applies" in (extra := f.json_schema_extra or {})
}
ONLINE_FIELDS = tuple(n for n, a in APPLIES.items() if a == ONLINE["applies"])
_APPLIES_ON = tuple(dict.fromkeys(other for applies in APPLIES.values() for other in applies))  # the fields APPLIES reads


@functools.lru_cache(maxsize=None)
def stored_as(name: str, model: type[BaseModel] | None = None) -> Any:
    """The value of field `name` in a run stored before the field existed (recipe.options.Param.stored_as)."""
    field = (model or RunConfig).model_fields[name]
    extra = field.json_schema_extra if isinstance(field.json_schema_extra, dict) else {}
    return extra.get("stored_as", field.default)


_BOOL = TypeAdapter(bool)


def _is_true(value: Any) -> bool:
    """paper_scale as pydantic reads a bool (`paper_scale=true` from the command line); a bad value is
    refused by the field's own check after this."""
    try:
        return _BOOL.validate_python(value)
    except ValidationError:
        return False


def default_normalization(decomposition: str) -> str | None:
    """The paper's recipe normalization of a decomposition (None for an unregistered name)."""
    return DECOMPOSITIONS.declared(decomposition).default_normalization if decomposition in DECOMPOSITIONS else None


def phases(cfg: RunConfig) -> list[tuple[str, int]]:
    """(phase, last update of the phase) in order."""
    match cfg.mode:
        case "offline":
            return [("offline", cfg.num_updates)]
        case "online":
            return [("online", cfg.num_updates)]
        case "offline_to_online":
            return [("offline", cfg.num_updates), ("online", cfg.num_updates + cfg.online_updates)]
    raise ValueError(f"mode: '{cfg.mode}'")
