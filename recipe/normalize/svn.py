"""svn: SVN on the critic plus the actor-side remedy (the paper's default for mix)."""

from recipe.normalize.base import Normalization
from recipe.options import NORMALIZATIONS


@NORMALIZATIONS.register
class SVN(Normalization):
    name, label, colour, order = "svn", "SVN", "#BF5700", 3
    svn, actor = True, True
