"""none: neither remedy; the value scale reaches both losses as it is."""

from recipe.normalize.base import Normalization
from recipe.options import NORMALIZATIONS


@NORMALIZATIONS.register
class NoNormalization(Normalization):
    name, label, colour, order = "none", "no normalization", "#CC0000", 0
