"""svn_only: SVN on the critic without the actor-side remedy (the ablation arm that tells
what SVN does from what the remedy does)."""

from recipe.normalize.base import Normalization
from recipe.options import NORMALIZATIONS


@NORMALIZATIONS.register
class SVNOnly(Normalization):
    name, label, colour, order = "svn_only", "SVN only (no actor remedy)", "#7B3294", 2
    svn = True
