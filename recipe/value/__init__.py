"""Value learning: each option declared here, torch-free, behaves in its own file behind `base.ValueLearning`.
Plans, checks and reports read only the declarations; a behaviour subclasses its declaration,
which names it in `behaviour` (recipe/options.py)."""

from __future__ import annotations

from recipe.options import DECOMPOSITIONS, VALUE_LEARNING, Option, Param


@VALUE_LEARNING.register
class TD(Option):
    name, label, colour, order = "td", "TD", "#1B9E77", 0
    behaviour = "recipe.value.td:TD"
    compared_with = ("sarsa", "iql")


@VALUE_LEARNING.register
class SARSA(Option):
    name, label, colour, order = "sarsa", "SARSA", "#7570B3", 1
    behaviour = "recipe.value.sarsa:SARSA"


@VALUE_LEARNING.register
class IQL(Option):
    name, label, colour, order = "iql", "IQL", "#E7298A", 2
    behaviour = "recipe.value.iql:IQL"
    compared_with = ("sarsa",)
    params = (Param("expectile", 0.7, "IQL expectile tau.", gt=0.0, lt=1.0, tunable=True, per_member=True),)


@VALUE_LEARNING.register
class TD3(Option):
    name, label, colour, order = "td3", "TD3", "#66A61E", 3
    behaviour = "recipe.value.td3:TD3"
    compared_with = ()  # TD's comparisons are TD's own
    params = (Param("target_noise", 0.2, "TD3 target policy smoothing: std of the clipped noise on the next action (TD3: 0.2).", ge=0.0),)
    packs = False  # its own random draws: vmap over members refuses them (recipe/packed.py)


@VALUE_LEARNING.register
class OMIGA(Option):
    name, label, colour, order = "omiga", "OMIGA", "#A6761D", 4
    behaviour = "recipe.value.omiga:OMIGA"
    params = (
        Param(
            "omiga_alpha",
            10.0,
            "OMIGA's regularisation weight, dividing the local advantage (the authors': 10 on every task).",
            gt=0.0,
        ),
        Param(
            "omiga_grad_clip",
            1.0,
            "OMIGA: each network's gradient (policy, Q, V) clipped to this norm every update, as the authors' "
            "three optimizers do (their 1.0; 0 = not clipped, what runs before this setting did).",
            ge=0.0,
            before=0.0,
        ),
    )

    @classmethod
    def incompatible(cls, cfg) -> str:
        if not DECOMPOSITIONS.declared(cfg.decomposition).has_local:
            allowed = ", ".join(n for n in DECOMPOSITIONS.names() if DECOMPOSITIONS.declared(n).has_local)
            return f"'omiga' needs per-agent utilities; decomposition '{cfg.decomposition}' has none (allowed: {allowed})"
        return ""
