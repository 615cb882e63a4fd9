"""The design axes' registries. An option declares everything about itself (name, its parameters,
the shared fields it reads, figure label, colour and order, what it stands for and is compared
with, what it cannot run with) in a torch-free class registered with a decorator,
`@DECOMPOSITIONS.register`, and behaves behind the axis's interface in a subclass of that
declaration. The package's own are declared in their folder's `__init__.py` and behave in one file
each, which the declaration's `behaviour` names ("module:Class"), imported when a run builds one:
so plans, checks and reports, which read declarations only, never import torch. An option from
outside the package (a user's, a test's: modules named in $RECIPE_OPTIONS, comma separated,
imported with the folders) may be one class that is both.

    recipe/decompose/  cen, mix, vdn, dec, ...  recipe/value/      td, sarsa, iql, td3
    recipe/extract/    brac, awr, ...           recipe/normalize/  none, actor, svn_only, svn

An option's `params` become RunConfig fields (recipe.config builds it from every registered
option's), in the run id only when the option is chosen; `tunable` ones are selected over in the
figures (as alpha is), `per_member` ones may differ inside one pack (the option keeps them as
tensors). A shared field (alpha) is in the run id only when a chosen option `reads` it.
"""

from __future__ import annotations

import importlib
import os
from dataclasses import dataclass
from typing import Any, ClassVar

UNSET = object()


@dataclass(frozen=True)
class Param:
    """A setting an option owns: the RunConfig field `name` (its type that of `default`)."""

    name: str
    default: Any
    doc: str
    ge: float | None = None
    gt: float | None = None
    le: float | None = None
    lt: float | None = None
    tunable: bool = False  # figures take the best over its values, per cell (as alpha and expectile)
    per_member: bool = False  # may differ between the members of one pack (held as a tensor by the option)
    choices: tuple = ()  # the values it takes, where they are names
    before: Any = UNSET  # what the code computed before the param existed, where not `default` (see stored_as)

    @property
    def stored_as(self) -> Any:
        """What a run stored before this param existed computed with: at this value a run keeps the id
        it had then, and a stored row without the field reads as it. It is the default, unless the
        param made an author's setting the default where the code did otherwise (then `before`)."""
        return self.default if self.before is UNSET else self.before


class Option:
    """What every option of every axis declares."""

    name: ClassVar[str] = ""
    params: ClassVar[tuple[Param, ...]] = ()  # its own settings: RunConfig fields in the run id only when it is chosen
    fields: ClassVar[tuple[str, ...]] = ()  # other RunConfig fields only this option reads (sizes with task defaults)
    reads: ClassVar[tuple[str, ...]] = ()  # shared fields it reads (alpha): in the run id only when a chosen option reads them
    stands_for: ClassVar[str] = ""  # the published algorithm it reproduces, if any (the report's compatibility figure)
    compared_with: ClassVar[tuple[str, ...]] = ()  # options of its axis the statistics test it against: P(this > that)
    label: ClassVar[str] = ""  # in figures (default: the name)
    colour: ClassVar[str] = "#9A9A9A"
    order: ClassVar[int] = 100  # position in figures and tables, then the name
    packs: ClassVar[bool] = True  # False: runs with this option train alone (random draws of its own)
    behaviour: ClassVar[str] = ""  # "module:Class": the subclass of this declaration that behaves (empty: this class)

    @classmethod
    def incompatible(cls, cfg) -> str:
        """Why this option cannot run with the rest of a RunConfig ('' when it can)."""
        return ""

    @classmethod
    def owned(cls) -> tuple[str, ...]:
        """Every RunConfig field only this option reads: its params and its `fields`."""
        return tuple(p.name for p in cls.params) + cls.fields


class Registry:
    def __init__(self, axis: str, package: str):
        self.axis, self.package = axis, package
        self._options: dict[str, type] = {}  # declarations
        self._behaviours: dict[str, type] = {}
        self._owned: frozenset[str] | None = None
        self._imported = False

    def register(self, cls: type) -> type:
        self._owned = None
        if not cls.name:
            raise TypeError(f"{cls.__name__}: an option of {self.axis} needs a name")
        if self._options.get(cls.name, cls) is not cls:
            raise ValueError(f"{self.axis}: '{cls.name}' is registered twice ({self._options[cls.name].__name__}, {cls.__name__})")
        # A subclass that names no label or colour of its own is not drawn as its parent: its name,
        # and the figures' next free colour (Option.colour's grey marks "none set").
        for attribute in ("label", "colour"):
            if attribute not in vars(cls):
                setattr(cls, attribute, getattr(Option, attribute))
        for other in self._options.values():
            if other is cls:
                continue
            label = cls.label or cls.name
            if (other.label or other.name) == label:
                raise ValueError(f"{self.axis}={cls.name}: its label '{label}' is {other.name}'s; give it a label of its own")
            if cls.colour != Option.colour and other.colour == cls.colour:
                raise ValueError(f"{self.axis}={cls.name}: its colour {cls.colour} is {other.name}'s; give it a colour of its own")
        self._options[cls.name] = cls
        self._behaviours.pop(cls.name, None)
        return cls

    def unregister(self, name: str) -> None:
        """Drop an option (tests that register a toy one)."""
        self._options.pop(name, None)
        self._behaviours.pop(name, None)
        self._owned = None

    def owned(self) -> frozenset[str]:
        """Every field some option of this axis owns (Option.owned), kept until an option registers."""
        if self._owned is None:
            self._owned = frozenset(f for option in self.options() for f in option.owned())
        return self._owned

    def _loaded(self) -> dict[str, type]:
        if not self._imported:  # once: a sweep's plan asks hundreds of thousands of times
            importlib.import_module(self.package)  # its __init__ imports every option file
            self._imported = True
            _load_plugins()
        return self._options

    def __contains__(self, name: object) -> bool:
        return name in self._loaded()

    def declared(self, name: str) -> type:
        """The option's declaration: what plans, checks and reports read (torch-free)."""
        options = self._loaded()
        if name not in options:
            raise ValueError(f"{self.axis}: unknown option '{name}'; allowed: {', '.join(self.names())}")
        return options[name]

    def __getitem__(self, name: str) -> type:
        """The option with its behaviour: what a run builds (importing it imports torch)."""
        if name not in self._behaviours:
            self._behaviours[name] = self._behaviour(self.declared(name))
        return self._behaviours[name]

    def _behaviour(self, declared: type) -> type:
        where = vars(declared).get("behaviour", "")  # one inherited from a parent: this class is its own
        if not where:
            return declared
        module, _, qualname = where.partition(":")
        try:
            cls = getattr(importlib.import_module(module), qualname)
        except (ImportError, AttributeError) as exc:
            raise ImportError(f"{self.axis}={declared.name}: cannot import its behaviour '{where}' ({exc})") from exc
        if not (isinstance(cls, type) and issubclass(cls, declared)):
            raise TypeError(f"{self.axis}={declared.name}: its behaviour '{where}' must subclass its declaration {declared.__qualname__}")
        # What a run does must be what plans and reports read: every declared value alike.
        for attribute in declared_attributes(declared):
            if getattr(cls, attribute) != getattr(declared, attribute):
                raise TypeError(
                    f"{self.axis}={declared.name}: its behaviour '{where}' has {attribute}={getattr(cls, attribute)!r}, "
                    f"its declaration {getattr(declared, attribute)!r}; declare what the behaviour does"
                )
        return cls

    def names(self) -> list[str]:
        """Every registered name, in figure order."""
        return sorted(self._loaded(), key=lambda n: (self._options[n].order, n))

    def options(self) -> list[type]:
        """Every declaration, in figure order (`registry[name]` for an option's behaviour)."""
        return [self._options[n] for n in self.names()]

    def check(self, name: str) -> str:
        """For pydantic: the name, or a ValueError naming the allowed ones."""
        self.declared(name)
        return name

    def sort_key(self, name: str) -> tuple:
        """Registered options in figure order, anything else after them by name."""
        options = self._loaded()
        return (0, options[name].order, name) if name in options else (1, 0, str(name))

    def label(self, name: str) -> str:
        option = self._loaded().get(name)
        return (option.label or option.name) if option else str(name)


def declared_attributes(declared: type) -> list[str]:
    """Every value a declaration gives (its class attributes that are not methods), but `behaviour`."""
    return [a for a in dir(declared) if not a.startswith("_") and a != "behaviour" and not callable(getattr(declared, a))]


def plugin_modules() -> list[str]:
    """Modules of options from outside the package ($RECIPE_OPTIONS, comma separated)."""
    return [m.strip() for m in os.environ.get("RECIPE_OPTIONS", "").split(",") if m.strip()]


_plugins_loaded = False


def _load_plugins() -> None:
    global _plugins_loaded
    if _plugins_loaded:
        return
    _plugins_loaded = True  # first: a plugin's own imports may ask a registry again
    for module in plugin_modules():
        try:
            importlib.import_module(module)
        except ImportError as exc:
            raise ImportError(f"RECIPE_OPTIONS: cannot import '{module}' ({exc})") from exc


def load_all() -> None:
    """Import every axis's folder and the plugin modules: every option registered."""
    for registry in ALL.values():
        registry._loaded()


def params() -> dict[str, tuple[Param, list[str]]]:
    """Every registered option's params by field name, with who declares it (`value_learning=iql`;
    one param may be several options' where they declare it alike)."""
    load_all()
    out: dict[str, tuple[Param, list[str]]] = {}
    for axis, registry in ALL.items():
        for option in registry.options():
            for param in option.params:
                if param.name in out and out[param.name][0] != param:
                    raise TypeError(f"{axis}={option.name} and {out[param.name][1][0]} declare the param '{param.name}' differently")
                out.setdefault(param.name, (param, []))[1].append(f"{axis}={option.name}")
    return out


DECOMPOSITIONS = Registry("decomposition", "recipe.decompose")
VALUE_LEARNING = Registry("value_learning", "recipe.value")
EXTRACTIONS = Registry("extraction", "recipe.extract")
NORMALIZATIONS = Registry("normalization", "recipe.normalize")
AXES: dict[str, Registry] = {r.axis: r for r in (DECOMPOSITIONS, VALUE_LEARNING, EXTRACTIONS, NORMALIZATIONS)}
# Options within an option: the mixer's stabilizer (recipe/stabilize/, read only by mix).
STABILIZERS = Registry("mixer_stabilizer", "recipe.stabilize")
SUB_OPTIONS: dict[str, Registry] = {STABILIZERS.axis: STABILIZERS}
ALL: dict[str, Registry] = {**AXES, **SUB_OPTIONS}
