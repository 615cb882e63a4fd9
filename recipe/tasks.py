"""Tasks: what a `task=` name means. Each knows its environment spec, how to make its environment,
its datasets, and the defaults that make one of its runs sensible (the config layers them in)."""

from __future__ import annotations

import difflib
from collections.abc import Callable
from dataclasses import dataclass, field

from recipe.data.offline import OfflineData
from recipe.envs.base import EnvSpec, MultiAgentEnv


@dataclass(frozen=True)
class Task:
    name: str
    spec: EnvSpec
    make_env: Callable[[], MultiAgentEnv] | None
    load_dataset: Callable[[str], OfflineData]
    datasets: tuple[str, ...]
    defaults: dict = field(default_factory=dict)

    @property
    def default_dataset(self) -> str:
        return self.datasets[0]


def _two_step_game() -> Task:
    from recipe.envs import two_step

    def load(name: str) -> OfflineData:
        return OfflineData.from_steps(two_step.uniform_dataset_arrays(), {"task": "two_step_game", "quality": name, "source": "recipe"})

    return Task(
        name="two_step_game",
        spec=two_step.SPEC,
        make_env=two_step.TwoStepGame,
        load_dataset=load,
        datasets=("uniform",),
        # One run takes about five seconds on 2 CPU cores. The whole dataset is 32 transitions, so a
        # batch of 64 covers it; the paper's 32 x 20 would only repeat it.
        defaults=dict(
            hidden_dim=64, hidden_layers=2, num_updates=1000, lr=1e-3, alpha=0.1, polyak=0.01,
            batch_sequences=8, sequence_length=8, log_every=100, eval_every=500, eval_episodes=1,
        ),
    )


_FACTORIES: dict[str, Callable[[], Task]] = {"two_step_game": _two_step_game}
_CACHE: dict[str, Task] = {}


def task_names() -> list[str]:
    return sorted(_FACTORIES)


def get_task(name: str) -> Task:
    if name not in _FACTORIES:
        close = difflib.get_close_matches(str(name), _FACTORIES, n=1)
        hint = f" (did you mean '{close[0]}'?)" if close else ""
        raise ValueError(f"task: unknown task '{name}'{hint}; allowed: {', '.join(task_names())}")
    if name not in _CACHE:
        _CACHE[name] = _FACTORIES[name]()
    return _CACHE[name]
