"""Mixer stabilizers (mix only): each option declared here, torch-free, behaves in its own file behind `base.MixerStabilizer`.
Plans, checks and reports read only the declarations; a behaviour subclasses its declaration,
which names it in `behaviour` (recipe/options.py)."""

from __future__ import annotations

from recipe.options import STABILIZERS, Option, Param


@STABILIZERS.register
class NoStabilizer(Option):
    name, label, order = "none", "QMIX mixer", 0
    behaviour = "recipe.stabilize.none:NoStabilizer"


@STABILIZERS.register
class StateNorm(Option):
    name, label, order = "state_norm", "standardised state", 1
    behaviour = "recipe.stabilize.state_norm:StateNorm"


@STABILIZERS.register
class Convex(Option):
    name, label, order = "convex", "convex mixing weights", 2
    behaviour = "recipe.stabilize.convex:Convex"


@STABILIZERS.register
class GainPenalty(Option):
    name, label, order = "gain_penalty", "gain penalty", 3
    behaviour = "recipe.stabilize.gain_penalty:GainPenalty"
    params = (Param("mixer_gain_bound", 0.0, "Gain above which gain_penalty acts (0: the number of agents, VDN's gain).", ge=0.0),)
