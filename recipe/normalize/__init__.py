"""Normalization of the value scale: each option declared here, torch-free, behaves in its own file behind `base.Normalization`.
Plans, checks and reports read only the declarations; a behaviour subclasses its declaration,
which names it in `behaviour` (recipe/options.py). The maths (SVN, the actor-side
remedy) is in scale.py."""

from __future__ import annotations

from recipe.options import NORMALIZATIONS, Option


@NORMALIZATIONS.register
class NoNormalization(Option):
    name, label, colour, order = "none", "no normalization", "#CC0000", 0
    behaviour = "recipe.normalize.none:NoNormalization"


@NORMALIZATIONS.register
class ActorRemedy(Option):
    name, label, colour, order = "actor", "actor-side remedy", "#D4A017", 1
    behaviour = "recipe.normalize.actor:ActorRemedy"


@NORMALIZATIONS.register
class SVNOnly(Option):
    name, label, colour, order = "svn_only", "SVN only (no actor remedy)", "#7B3294", 2
    behaviour = "recipe.normalize.svn_only:SVNOnly"


@NORMALIZATIONS.register
class SVN(Option):
    name, label, colour, order = "svn", "SVN", "#BF5700", 3
    behaviour = "recipe.normalize.svn:SVN"
