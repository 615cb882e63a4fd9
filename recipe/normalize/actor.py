"""actor: the actor-side remedy only (the paper's default for cen, vdn and dec)."""

from recipe.normalize.base import Normalization
from recipe.options import NORMALIZATIONS


@NORMALIZATIONS.register
class ActorRemedy(Normalization):
    name, label, colour, order = "actor", "actor-side remedy", "#D4A017", 1
    actor = True
