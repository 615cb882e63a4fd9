"""Tasks: what a `task=` name means. Each knows how to make its environment (and so its spec),
its datasets, and the defaults that make one of its runs sensible (the config layers them in).

Names: two_step_game; the paper's MA-MuJoCo tasks 2ant, 3hopper, 6halfcheetah and any
`mamujoco:<Scenario>:<agent_conf>` (e.g. mamujoco:Walker2d:2x3); MPE simple_spread
(continuous) and simple_spread_discrete; SMAX maps 3m, 2s3z, terran_5_vs_5, zerg_5_vs_5
(the `smax` extra).
"""

from __future__ import annotations

import difflib
import functools
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from recipe.data.offline import OfflineData
from recipe.data.store import is_dataset, load_dataset
from recipe.data.vault import in_vault, read_vault
from recipe.envs.base import EnvSpec, MultiAgentEnv


@dataclass(frozen=True)
class Task:
    name: str
    make_env: Callable[[], MultiAgentEnv]
    load_dataset: Callable[[str], OfflineData] | None = None
    datasets: tuple[str, ...] = ()
    defaults: dict = field(default_factory=dict)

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

    def accepts_dataset(self, name: str) -> bool:
        """A quality of this task, `<task>/<quality>`, a published OG-MARL name
        (`omiga/mamujoco/2ant/Expert`, resolved in the cache: plans need no data present), or a
        dataset folder (ours or a vault's quality)."""
        return _quality(self.name, name) in self.datasets or _published(name) is not None or is_dataset(name) or in_vault(name)

    def dataset(self, name: str) -> OfflineData:
        quality = _quality(self.name, name)
        if quality in self.datasets and self.load_dataset is not None:
            return self.load_dataset(quality)
        published = _published(name)
        if published is not None:
            download_name, folder = published
            if not folder.is_dir():
                raise FileNotFoundError(f"dataset: {folder} is not in the cache; run `recipe data download {download_name}`")
            name = str(folder)
        if is_dataset(name):
            steps, meta = load_dataset(name)
        elif in_vault(name):
            steps, meta = read_vault(name)
        else:
            allowed = ", ".join(self.datasets) or "none yet"
            raise ValueError(f"dataset: task '{self.name}' has no dataset '{name}'; allowed: {allowed}, a published name or a dataset path")
        return OfflineData.from_steps(steps, meta)


def _published(name: str) -> tuple[str, Path] | None:
    """`<source>/<env>/<scenario>/<Quality>` of OG-MARL's table -> (download name, its vault quality folder in the cache)."""
    from recipe.data.build import cache_dir
    from recipe.data.download import DATASETS, vault_path

    key, _, quality = str(name).rpartition("/")
    if key not in DATASETS or quality not in DATASETS[key].qualities:
        return None
    return key, vault_path(key, cache_dir() / "og-marl") / quality


def _quality(task: str, name: str) -> str:
    prefix = f"{task}/"
    return name[len(prefix) :] if name.startswith(prefix) else name


def _built(name: str, make_env: Callable[[], MultiAgentEnv]) -> Callable[[str], OfflineData]:
    """Load a built tier (building it into the cache on first use); its scores use the tiers' own
    reference (the paper's rule) under the key `<task>@recipe`."""

    def load(quality: str) -> OfflineData:
        from recipe.data.build import build, reference
        from recipe.scores import register_reference

        steps, meta = load_dataset(build(name, quality, make_env))
        ref = reference(name, make_env)
        if ref is not None:
            register_reference(f"{name}@recipe", *ref, source="marl-recipe built tiers (medium_replay min, expert max)")
            meta["reference_key"] = f"{name}@recipe"
        return OfflineData.from_steps(steps, meta)

    return load


def _env_task(name: str, make_env: Callable[[], MultiAgentEnv]) -> Task:
    from recipe.data.build import qualities

    return Task(name=name, make_env=make_env, load_dataset=_built(name, make_env), datasets=qualities(name))


def _two_step_game(name: str) -> Task:
    from recipe.envs import two_step

    def load(quality: str) -> OfflineData:
        return OfflineData.from_steps(two_step.uniform_dataset_arrays(), {"task": name, "quality": quality, "source": "recipe"})

    return Task(
        name=name,
        make_env=two_step.TwoStepGame,
        load_dataset=load,
        datasets=("uniform",),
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


def _mamujoco(name: str) -> Task:
    from recipe.envs.mamujoco import PAPER_TASKS, MaMuJoCo

    if name in PAPER_TASKS:
        scenario, agent_conf = PAPER_TASKS[name]
    else:
        parts = name.split(":")
        if len(parts) != 3 or not all(parts[1:]):
            raise ValueError(f"task: '{name}' should look like mamujoco:<Scenario>:<agent_conf>, e.g. mamujoco:Walker2d:2x3")
        scenario, agent_conf = parts[1], parts[2]
    return _env_task(name, functools.partial(MaMuJoCo, scenario, agent_conf))


def _simple_spread(name: str) -> Task:
    from recipe.envs.mpe import SimpleSpread

    return _env_task(name, functools.partial(SimpleSpread, continuous=name == "simple_spread"))


def _smax(name: str) -> Task:
    from recipe.envs.smax import SMAX

    return _env_task(name, functools.partial(SMAX, name))


_FACTORIES: dict[str, Callable[[str], Task]] = {
    "two_step_game": _two_step_game,
    **{n: _mamujoco for n in ("2ant", "3hopper", "6halfcheetah")},
    "simple_spread": _simple_spread,
    "simple_spread_discrete": _simple_spread,
    **{n: _smax for n in ("3m", "2s3z", "terran_5_vs_5", "zerg_5_vs_5")},
}
_CACHE: dict[str, Task] = {}


def task_names() -> list[str]:
    return sorted(_FACTORIES) + ["mamujoco:<Scenario>:<agent_conf>"]


def get_task(name: str) -> Task:
    factory = _mamujoco if str(name).startswith("mamujoco:") else _FACTORIES.get(name)
    if factory is None:
        close = difflib.get_close_matches(str(name), _FACTORIES, n=1)
        hint = f" (did you mean '{close[0]}'?)" if close else ""
        raise ValueError(f"task: unknown task '{name}'{hint}; allowed: {', '.join(task_names())}")
    if name not in _CACHE:
        _CACHE[name] = factory(name)
    return _CACHE[name]
