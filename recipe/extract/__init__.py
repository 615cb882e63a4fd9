"""Policy extraction: each option declared here, torch-free, behaves in its own file behind `base.Extraction`.
Plans, checks and reports read only the declarations; a behaviour subclasses its declaration,
which names it in `behaviour` (recipe/options.py)."""

from __future__ import annotations

from recipe.options import EXTRACTIONS, Option, Param


@EXTRACTIONS.register
class BRAC(Option):
    name, label, colour, order = "brac", "BRAC", "#B2182B", 0
    behaviour = "recipe.extract.brac:BRAC"
    reads = ("alpha",)


@EXTRACTIONS.register
class AWR(Option):
    name, label, colour, order = "awr", "AWR", "#4D9221", 1
    behaviour = "recipe.extract.awr:AWR"
    compared_with = ("brac",)
    params = (Param("awr_max_weight", 100.0, "AWR weights are clipped at this value.", gt=0.0),)
    reads = ("alpha",)


@EXTRACTIONS.register
class OMIGAPolicy(Option):
    name, label, colour, order = "omiga", "OMIGA (weighted BC)", "#8C6BB1", 2
    behaviour = "recipe.extract.omiga:OMIGAPolicy"
    stands_for = "OMIGA"

    @classmethod
    def incompatible(cls, cfg) -> str:
        if cfg.value_learning == "omiga":
            return ""
        return f"'omiga' weighs BC by OMIGA's local values: it needs value_learning=omiga (got '{cfg.value_learning}')"


@EXTRACTIONS.register
class MACFlow(Option):
    name, label, colour, order = "macflow", "MAC-Flow", "#E6AB02", 3
    behaviour = "recipe.extract.macflow:MACFlow"
    stands_for = "MAC-Flow"
    params = (
        Param("flow_steps", 10, "MAC-Flow: Euler steps integrating the flow policy (the authors' 10).", ge=1),
        Param(
            "macflow_discrete_q",
            "argmax",
            "MAC-Flow, discrete actions: what the critic sees of the one-step actor. argmax: the one-hot argmax, "
            "no gradient, so Q never reaches the actor (the authors' code, the paper's compatibility table); "
            "softmax: the softmax over legal actions, so Q guides it (what runs before this setting did). "
            "Continuous actions ignore it.",
            choices=("argmax", "softmax"),
            before="softmax",
        ),
    )
    reads = ("alpha",)
    packs = False  # its own random draws: vmap over members refuses them (recipe/packed.py)
