"""actor: the actor-side remedy only (the paper's default for cen, vdn and dec)."""

from recipe import normalize
from recipe.normalize.base import Normalization


class ActorRemedy(normalize.ActorRemedy, Normalization):
    actor = True
