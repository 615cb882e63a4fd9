"""none: the paper's mixer (raw state into the hypernetworks, |w| as mixing weights)."""

from recipe import stabilize
from recipe.stabilize.base import MixerStabilizer


class NoStabilizer(stabilize.NoStabilizer, MixerStabilizer):
    """The interface's defaults: the QMIX mixer."""
