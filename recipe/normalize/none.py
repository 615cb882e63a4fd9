"""none: neither remedy; the value scale reaches both losses as it is."""

from recipe import normalize
from recipe.normalize.base import Normalization


class NoNormalization(normalize.NoNormalization, Normalization):
    """The interface's defaults: both remedies off."""
