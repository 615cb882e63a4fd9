"""Value decomposition: each option declared here, torch-free, behaves in its own file behind `base.Decomposition`.
Plans, checks and reports read only the declarations; a behaviour subclasses its declaration,
which names it in `behaviour` (recipe/options.py)."""

from __future__ import annotations

from typing import ClassVar

from recipe.options import DECOMPOSITIONS, Option


class DecompositionOption(Option):
    """What a decomposition declares beyond every option's."""

    default_normalization: ClassVar[str] = "actor"  # the paper's recipe: the actor-side remedy (mix: SVN)
    # Per-agent utilities with their weights (`local`, `mix_local`): OMIGA needs them. A behaviour
    # has them when the class whose `q_values` it computes defines both (base.Decomposition).
    has_local: ClassVar[bool] = False


@DECOMPOSITIONS.register
class Centralized(DecompositionOption):
    name, label, colour, order = "cen", "Cen", "#333F48", 0
    behaviour = "recipe.decompose.centralized:Centralized"


@DECOMPOSITIONS.register
class Mix(DecompositionOption):
    name, label, colour, order = "mix", "Mix", "#BF5700", 1
    behaviour = "recipe.decompose.mix:Mix"
    has_local = True
    compared_with = ("cen", "vdn", "dec")
    fields = ("mixer_embed_dim", "hypernet_hidden_dim", "freeze_mixer", "mixer_stabilizer")
    default_normalization = "svn"  # the paper: SVN keeps the non-linear mixer stable


@DECOMPOSITIONS.register
class VDN(DecompositionOption):
    name, label, colour, order = "vdn", "VDN", "#005F86", 2
    behaviour = "recipe.decompose.vdn:VDN"
    has_local = True


@DECOMPOSITIONS.register
class Decentralized(DecompositionOption):
    name, label, colour, order = "dec", "Dec", "#7A9A5A", 3
    behaviour = "recipe.decompose.decentralized:Decentralized"
    has_local = True


@DECOMPOSITIONS.register
class StateWeightedLinear(DecompositionOption):
    name, label, colour, order = "lin", "Lin (OMIGA)", "#8C6BB1", 4
    behaviour = "recipe.decompose.linear:StateWeightedLinear"
    has_local = True
    fields = ("hypernet_hidden_dim",)
