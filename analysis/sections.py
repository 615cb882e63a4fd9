"""A report is a list of sections, each drawn by a registered figure. Figures register as options
do: the package's in analysis/report.py, a user's in a module named in $RECIPE_OPTIONS (imported
with the options), with the decorator

    @figure("(i) my figure")              # its label: the report lists figures in label order
    def my_sections(results) -> list[Section]:
        ...                               # raise Skip("what the store lacks") where it cannot draw

A `resampled` figure also takes `recipe report --resamples`. A label registered twice is refused
here; a section name two figures both draw (one image would overwrite the other) when a report
is rendered. Nothing here imports the rest of `analysis`, so a plugin may import it at any time.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

Build = Callable[..., list["Section"]]


@dataclass
class Section:
    name: str  # file stem of its images
    title: str
    figure: Any = None  # a matplotlib Figure, or None for tables only
    caption: str = ""
    tables: list[tuple[str, str]] = field(default_factory=list)  # (heading, HTML)


class Skip(Exception):
    """A figure whose data the store does not have; the message says what is absent."""


_FIGURES: dict[str, tuple[Build, bool]] = {}  # label -> (build, takes resamples)


def figure(label: str, resampled: bool = False) -> Callable[[Build], Build]:
    def register(build: Build) -> Build:
        if _FIGURES.get(label, (build,))[0] is not build:
            raise ValueError(f"report figure '{label}' is registered twice ({_FIGURES[label][0].__qualname__}, {build.__qualname__})")
        _FIGURES[label] = (build, resampled)
        return build

    return register


def unregister(label: str) -> None:
    """Drop a figure (tests that register a toy one)."""
    _FIGURES.pop(label, None)


def registered() -> list[tuple[str, Build, bool]]:
    """Every figure, plugins' included, in label order: (label, build, resampled)."""
    from recipe.options import load_all

    load_all()  # the plugin modules, where users' figures register
    return [(label, *_FIGURES[label]) for label in sorted(_FIGURES)]


def unique_names(built: list[tuple[str, Section]]) -> None:
    """Refuse two figures drawing a section of one name: one's image files would be the other's."""
    seen: dict[str, str] = {}
    for label, section in built:
        if section.name in seen:
            raise ValueError(
                f"report figure '{label}' draws a section named '{section.name}', as '{seen[section.name]}' does: "
                "one image would overwrite the other; give it a name of its own"
            )
        seen[section.name] = label
