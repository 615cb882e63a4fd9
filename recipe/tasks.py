"""Tasks: what a `task=` name means. Each knows how to make its environment (and so its spec),
its datasets, and the defaults that make one of its runs sensible (the config layers them in).

A task has one or more layouts: the environment as one family of datasets recorded it (the
paper's MA-MuJoCo data in OMIGA's layout, its simple_spread data in OMAR's; the built tiers in the
first, default layout). A run trains, evaluates and is scored in its dataset's layout
(`Task.resolve`), and a dataset is read under its layout's rules (time-limit ends).

Names: `task_names()`, from `_FACTORIES` below, the one list (RunConfig's `task` help and the
README's task table follow it; tests/test_option_params.py checks the README). A named MA-MuJoCo
task is one `declare_mamujoco` line (here, or in a module named in $RECIPE_OPTIONS); a task on
another adapter is one factory and its line there.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import socket
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from recipe.data.episode_ends import TimeLimitEnds
from recipe.data.store import is_dataset, open_dataset
from recipe.data.vault import in_vault
from recipe.datasets import _header, _is_path, _published, _published_qualities, _quality, _read, _scored_as_tier
from recipe.envs.base import EnvSpec, MultiAgentEnv
from recipe.envs.mamujoco import PAPER_TASKS

if TYPE_CHECKING:  # torch: imported when a run reads its data, not by a plan or a report
    from recipe.data.offline import OfflineData

AUTO = "auto"


@dataclass(frozen=True)
class Layout:
    """One way a task's environment is presented (observations, state, actions, reward, ends), as
    one family of datasets recorded it. A run trains and is evaluated in its dataset's layout."""

    name: str
    make_env: Callable[[], MultiAgentEnv]
    about: str
    families: tuple[str, ...] = ()  # OG-MARL `<source>/<env>` recorded in it: published names and cache paths
    reference: str | None = None  # recipe.references key its returns are scored against (None: not scored)
    time_limit: TimeLimitEnds | None = None  # its recorded data stores time-limit ends as terminals


@dataclass(frozen=True)
class Task:
    name: str
    layouts: tuple[Layout, ...]  # the first is the default, and the one built tiers are recorded in
    load_dataset: Callable[[str, int], OfflineData] | None = None  # (quality, size: 0 = full) -> data
    datasets: tuple[str, ...] = ()
    defaults: dict = field(default_factory=dict)  # config defaults of its runs (sizes: see STUDY_SIZE; paper_scale drops them)
    layout: str = ""  # the layout this Task object presents ("" = the first)
    discrete_control: bool = False  # drawn in the report's discrete-control figure (SMAC-style maps, discrete MPE)
    smac_tiers: bool = False  # built tiers named as OG-MARL's SMAC datasets (good, medium, poor, replay)
    row_extras: Callable | None = None  # (RunResult) -> (store columns, text): what a run adds to its row and printout

    @property
    def current(self) -> Layout:
        return next((lay for lay in self.layouts if lay.name == self.layout), self.layouts[0])

    @property
    def make_env(self) -> Callable[[], MultiAgentEnv]:
        return self.current.make_env

    @property
    def default_dataset(self) -> str:
        return self.datasets[0] if self.datasets else ""

    @functools.cached_property
    def spec(self) -> EnvSpec:
        env = self.make_env()
        try:
            return env.spec
        finally:
            env.close()

    def in_layout(self, name: str) -> Task:
        return get_task(self.name, layout=name)

    def layout_of(self, dataset: str, data: OfflineData | None = None) -> str:
        """The layout a dataset was recorded in: what its metadata says (our writers record it), else
        its OG-MARL family (a published name, or a cache path .../<source>/<env>/<scenario>.vlt), else
        the one layout whose sizes match its own; built tiers and anything else: the default."""
        names = {lay.name for lay in self.layouts}
        if len(names) == 1 or _quality(self.name, dataset) in self.datasets:
            return self.layouts[0].name
        header = _header(dataset) if data is None else {**data.metadata, **_sizes_of(data)}
        if header.get("layout") in names:
            return header["layout"]
        family = header.get("family")
        for lay in self.layouts:
            if family and family in lay.families:
                return lay.name
        if "obs_dim" in header:
            fits = [lay.name for lay in self.layouts if _fits(self.in_layout(lay.name).spec, header)]
            if len(fits) == 1:
                return fits[0]
        return self.layouts[0].name

    def resolve(self, layout: str = AUTO, dataset: str = "", data: OfflineData | None = None) -> Task:
        """This task in the layout a run uses: `layout` by name, or (auto) its dataset's."""
        return self.in_layout(self.layout_of(dataset, data) if layout == AUTO else layout)

    def accepts_dataset(self, name: str) -> bool:
        """A quality of this task, `<task>/<quality>`, a published OG-MARL name
        (`omiga/mamujoco/2ant/Expert`), or a path (a dataset folder of ours or a vault's quality):
        read from the name alone, so a config is built without touching the disk (what is on this
        machine is `dataset_problem`'s, asked once per study)."""
        published = _published(name)
        if published is not None:  # a published dataset of this task's scenario
            return published[0].rsplit("/", 1)[-1] == self.name
        if name.startswith(f"{self.name}/"):
            return _quality(self.name, name) in self.datasets
        if _published_qualities(name):  # a published dataset's name with a quality it does not have
            return False
        return name in self.datasets or _is_path(name)

    def read(self, name: str, size: int = 0) -> OfflineData:
        """The dataset, read under this layout's rules (its time-limit ends), not yet checked.
        `size`: transitions of a built tier (0: its full size)."""
        quality = _quality(self.name, name)
        if quality in self.datasets and self.load_dataset is not None:
            if self.current is not self.layouts[0]:
                raise ValueError(
                    f"dataset: the built tier '{quality}' of task '{self.name}' is recorded in layout '{self.layouts[0].name}', "
                    f"not '{self.current.name}'; drop layout= or give a dataset recorded in '{self.current.name}'"
                )
            return self.load_dataset(quality, size)
        if size:
            raise ValueError(f"dataset_size: {size} applies to built tiers only, not to '{name}'")
        data = _read(self.name, name, self.current.time_limit)
        return dataclasses.replace(data, metadata={**data.metadata, "layout": self.current.name})

    def dataset(self, name: str, size: int = 0) -> OfflineData:
        """The dataset, read under this layout's rules, refused if its sizes are not this layout's."""
        data = self.read(name, size)
        self.check_sizes(data)
        return data

    def check_sizes(self, data: OfflineData) -> None:
        """A dataset from another environment configuration would train and evaluate nonsense."""
        sizes = _sizes_of(data)
        wrong = [f"{k} {sizes[k]} (dataset) vs {e} (environment)" for k, e in _spec_sizes(self.spec).items() if sizes[k] != e]
        if wrong:
            others = [
                f"{lay.name} ({', '.join(f'{k} {v}' for k, v in _spec_sizes(self.in_layout(lay.name).spec).items())})"
                for lay in self.layouts
                if lay is not self.current
            ]
            hint = f"; its other layouts: {'; '.join(others)} (pick one with layout=NAME)" if others else ""
            source, quality = str(data.metadata.get("source", "")), str(data.metadata.get("quality", ""))
            source = source if source.endswith(quality) else f"{source} {quality}".strip()
            raise ValueError(
                f"dataset {source or '(given)'} does not match task '{self.name}' in layout '{self.current.name}': {'; '.join(wrong)}{hint}"
            )


def _spec_sizes(spec: EnvSpec) -> dict[str, int]:
    return {"agents": spec.n_agents, "obs_dim": spec.obs_dim, "state_dim": spec.state_dim, "action_dim": spec.action_dim}


def _sizes_of(data: OfflineData) -> dict[str, int]:
    return {
        "agents": data.obs.shape[1],
        "obs_dim": data.obs.shape[2],
        "state_dim": data.state.shape[1],
        "action_dim": data.actions.shape[2],
    }


def _fits(spec: EnvSpec, header: dict) -> bool:
    return all(header.get(k) == v for k, v in _spec_sizes(spec).items())


def dataset_problem(task_name: str, dataset: str) -> str:
    """What is wrong on this machine with a run's dataset ('' when nothing): a path that is not a
    dataset folder here, or a published dataset not yet downloaded. The preflight of `recipe
    train` and of a study (once per dataset), not of building a config."""
    task = get_task(task_name)
    if not dataset or _quality(task.name, dataset) in task.datasets:
        return ""  # a built tier: built on first use
    published = _published(dataset)
    if published is not None:
        return "" if published[1].is_dir() else f"dataset {dataset} is not in the cache; run `recipe data download {published[0]}`"
    folder = Path(dataset).expanduser()
    if not folder.exists():
        return f"dataset {dataset}: no such folder on {socket.gethostname()} (a published name or a dataset path: `recipe data list`)"
    if not (is_dataset(folder) or in_vault(folder)):
        return f"dataset {dataset}: neither a dataset folder of ours (meta.json and .npy files) nor a vault's quality folder"
    return ""


def _built(name: str, make_env: Callable[[], MultiAgentEnv]) -> Callable[[str], OfflineData]:
    """Load a built tier (building it into the cache on first use); its scores use the tiers' own
    reference (the paper's rule) under the key of their version, `<task>@recipe[-v<version>]`."""

    def load(quality: str, size: int = 0) -> OfflineData:
        from recipe.data.build import build, reference

        data = open_dataset(build(name, quality, make_env, size=size))  # read once per process while its files stay the same
        return _scored_as_tier(name, data, reference(name, make_env))

    return load


# The study size: what every committed small study (sweeps/small/*.yaml) trains its environment tasks
# at, and what a run on a 2-core CPU can finish: 2 x 64 networks, batches of 8 x 10, mixer embedding
# 16 and hypernetworks 64; 2ant 2 x 128 (sweeps/small/svn_long.yaml, mixer_stability_2ant.yaml). The
# paper's sizes are RunConfig's global defaults (4 x 512, 32 x 20, 32 / 128): `paper_scale=true`.
# The evaluation is not reduced: 10 episodes, the paper's, unless a spec says otherwise.
STUDY_SIZE = {
    "*": dict(hidden_dim=64, hidden_layers=2, batch_sequences=8, sequence_length=10, mixer_embed_dim=16, hypernet_hidden_dim=64),
    "2ant": dict(hidden_dim=128),
}


def study_size(name: str) -> dict:
    """The size defaults of environment task `name` (STUDY_SIZE's common entry and the task's own)."""
    return {**STUDY_SIZE["*"], **STUDY_SIZE.get(name, {})}


def _env_task(name: str, *layouts: Layout) -> Task:
    from recipe.data.meta import qualities

    return Task(
        name=name, layouts=layouts, load_dataset=_built(name, layouts[0].make_env), datasets=qualities(name), defaults=study_size(name)
    )


def _two_step_game(name: str) -> Task:
    from recipe.envs import two_step

    def load(quality: str, size: int = 0) -> OfflineData:
        from recipe.data.offline import OfflineData

        return OfflineData.from_steps(two_step.uniform_dataset_arrays(), {"task": name, "quality": quality, "source": "recipe"})

    return Task(
        name=name,
        layouts=(Layout("matrix", two_step.TwoStepGame, "the paper's two-step matrix game"),),
        load_dataset=load,
        datasets=("uniform",),
        row_extras=two_step.run_extras,  # its learned Q_tot matrices (the didactic figure reads them)
        # One run takes about five seconds on 2 CPU cores. The whole dataset is 32 transitions, so a
        # batch of 64 covers it; the paper's 32 x 20 would only repeat it.
        defaults=dict(
            hidden_dim=64,
            hidden_layers=2,
            num_updates=1000,
            lr=1e-3,
            alpha=0.1,
            polyak=0.01,
            batch_sequences=8,
            sequence_length=8,
            log_every=100,
            eval_every=500,
            eval_episodes=1,
            online_updates=1000,
            learning_starts=64,
            exploration_noise=0.2,
        ),
    )


MAMUJOCO_V1 = "gymnasium-robotics mamujoco_v1, v5 bodies, agent_obsk 1: each agent sees its own joints and their neighbours'"


# Named MA-MuJoCo tasks: name -> (scenario, agent_conf, agent_obsk). The paper's three, and any
# `declare_mamujoco` adds (in a module named in $RECIPE_OPTIONS, or here).
MAMUJOCO_TASKS: dict[str, tuple[str, str, int]] = {}


def _mamujoco(name: str) -> Task:
    from recipe.envs.mamujoco import MaMuJoCo

    if name in MAMUJOCO_TASKS:
        scenario, agent_conf, obsk = MAMUJOCO_TASKS[name]
    else:
        parts = name.split(":")
        if len(parts) != 3 or not all(parts[1:]):
            raise ValueError(f"task: '{name}' should look like mamujoco:<Scenario>:<agent_conf>, e.g. mamujoco:Walker2d:2x3")
        scenario, agent_conf, obsk = parts[1], parts[2], 1
    layouts = [Layout("mamujoco_v1", functools.partial(MaMuJoCo, scenario, agent_conf, obsk), MAMUJOCO_V1)]
    if name in PAPER_TASKS:
        from recipe.envs.omiga import EPISODE_LIMIT, OmigaMuJoCo

        omiga = Layout(
            "omiga",
            functools.partial(OmigaMuJoCo, name),
            "OMIGA's recording (the paper's data), on gymnasium v4 bodies: every agent sees the whole body's observation "
            "and its one-hot id, standardised; shared reward; time-limit ends stored as terminals",
            families=("omiga/mamujoco",),
            reference=name,
            time_limit=TimeLimitEnds(EPISODE_LIMIT, final_observation_rows=True),
        )
        layouts.append(omiga)
    return _env_task(name, *layouts)


def declare_mamujoco(name: str, scenario: str, agent_conf: str, agent_obsk: int = 1, defaults: dict | None = None) -> None:
    """A named task on the MA-MuJoCo adapter, in one line (from a module named in $RECIPE_OPTIONS,
    or here): `declare_mamujoco("2walker", "Walker2d", "2x3")`. Its built tiers, once recorded, are
    recipe/data/policies/<name>/tiers.json's; `defaults`: its runs' config defaults beyond the study
    size. The scenario and factorization are checked when its environment is first made."""
    if not name or ":" in name or "/" in name:
        raise ValueError(f"task: a declared task's name is a plain word, got {name!r}")
    if name in _FACTORIES and MAMUJOCO_TASKS.get(name) != (scenario, agent_conf, agent_obsk):
        raise ValueError(f"task: '{name}' is already a task; give the new one a name of its own")
    MAMUJOCO_TASKS[name] = (scenario, agent_conf, agent_obsk)
    if defaults:
        STUDY_SIZE[name] = {**STUDY_SIZE.get(name, {}), **defaults}
    _FACTORIES[name] = _mamujoco
    _CACHE.pop((name, ""), None)


def _simple_spread(name: str) -> Task:
    from recipe.envs.mpe import SimpleSpread

    continuous = name == "simple_spread"
    mpe2 = Layout(
        "mpe2", functools.partial(SimpleSpread, continuous=continuous), "mpe2 simple_spread_v3, local_ratio 0.5 (negative distance reward)"
    )
    if not continuous:
        return dataclasses.replace(_env_task(name, mpe2), discrete_control=True)
    from recipe.envs.omar import OmarSpread

    omar = Layout(
        "omar",
        OmarSpread,
        "OMAR's recording (the paper's MPE data) on mpe2's world: 2-D force actions, OMAR's positive "
        "inverse-distance reward; time-limit ends stored as terminals",
        families=("omar/mpe",),
        reference=name,
        time_limit=TimeLimitEnds(25, final_observation_rows=False),
    )
    return _env_task(name, mpe2, omar)


def _smax(name: str) -> Task:
    from recipe.envs.smax import SMAX

    layout = Layout("smax", functools.partial(SMAX, name), "jaxmarl SMAX, SMAC-style unit lists with legal-action masks")
    return dataclasses.replace(_env_task(name, layout), discrete_control=True, smac_tiers=True)


_FACTORIES: dict[str, Callable[[str], Task]] = {
    "two_step_game": _two_step_game,
    "simple_spread": _simple_spread,
    "simple_spread_discrete": _simple_spread,
    **{n: _smax for n in ("3m", "2s3z", "terran_5_vs_5", "zerg_5_vs_5")},
}
_CACHE: dict[tuple[str, str], Task] = {}
for _name, (_scenario, _agent_conf) in PAPER_TASKS.items():
    declare_mamujoco(_name, _scenario, _agent_conf)  # the paper's, which also have OMIGA's layout


def with_task_defaults(given: dict, name: str, keep_global: tuple[str, ...] = ()) -> dict:
    """A run's config keys layered on task `name`'s defaults (except `keep_global`, which keep
    RunConfig's), with its default dataset; a dataset or layout the task does not have is refused
    here, naming the field, so a config never names data its task cannot read."""
    task = get_task(name)
    merged = {**{k: v for k, v in task.defaults.items() if k not in keep_global}, **given}
    if not merged.get("dataset"):
        merged["dataset"] = task.default_dataset
    dataset = str(merged["dataset"])
    needs_data = merged.get("mode", "offline") != "online"
    if needs_data and not task.datasets and not dataset:
        declare = (
            "declare it as a named task (recipe.tasks.declare_mamujoco in a module named in RECIPE_OPTIONS), then "
            if ":" in task.name
            else ""
        )
        raise ValueError(
            f"dataset: task '{task.name}' has no offline dataset yet; give a dataset path (a folder of ours or a vault's "
            f"quality), use mode=online, or record built tiers for it: {declare}train a behaviour run (mode=online "
            "policy_dir=DIR), pick its tiers with `recipe data policies` (recipe/data/policies/<task>/tiers.json) and "
            "`recipe data record <task>`"
        )
    if needs_data and not task.accepts_dataset(dataset):
        published = _published_qualities(dataset)
        choices = [f"{dataset.rpartition('/')[0]}/{q}" for q in published] or list(task.datasets)
        close = difflib.get_close_matches(dataset, choices, n=1)
        hint = f" (did you mean '{close[0]}'?)" if close else ""
        raise ValueError(
            f"dataset: '{dataset}' is not a dataset of task '{task.name}'{hint}; allowed: {', '.join(task.datasets)}, "
            "a published name or a path (a folder: ./NAME)"
        )
    if merged.get("layout", AUTO) != AUTO:
        task.in_layout(str(merged["layout"]))  # refuses an unknown layout, naming the task's
    return merged


def task_extras(result) -> tuple[dict[str, float], str]:
    """What a run's task adds to its row (store columns) and to `recipe train`'s printout
    (`Task.row_extras`: the two-step game's Q_tot); nothing for other tasks or a run without its agent."""
    extras = get_task(result.config.task).row_extras
    return extras(result) if extras is not None and result.agent is not None else ({}, "")


def task_names() -> list[str]:
    return sorted(_FACTORIES) + ["mamujoco:<Scenario>:<agent_conf>"]


def get_task(name: str, layout: str = "") -> Task:
    """The task `name`, in its default layout or the one named."""
    if name not in _FACTORIES:
        from recipe.options import load_all

        load_all()  # tasks declared by the plugin modules ($RECIPE_OPTIONS)
    factory = _mamujoco if str(name).startswith("mamujoco:") else _FACTORIES.get(name)
    if factory is None:
        close = difflib.get_close_matches(str(name), _FACTORIES, n=1)
        hint = f" (did you mean '{close[0]}'?)" if close else ""
        raise ValueError(f"task: unknown task '{name}'{hint}; allowed: {', '.join(task_names())}")
    if (name, "") not in _CACHE:
        _CACHE[name, ""] = factory(name)
    base = _CACHE[name, ""]
    if layout and layout != base.layouts[0].name:
        if (name, layout) not in _CACHE:
            names = [lay.name for lay in base.layouts]
            if layout not in names:
                raise ValueError(f"layout: task '{name}' has no layout '{layout}'; it has: {AUTO}, {', '.join(names)}")
            _CACHE[name, layout] = dataclasses.replace(base, layout=layout)
        return _CACHE[name, layout]
    return base
