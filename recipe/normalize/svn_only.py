"""svn_only: SVN on the critic without the actor-side remedy (the ablation arm that tells
what SVN does from what the remedy does)."""

from recipe import normalize
from recipe.normalize.base import Normalization


class SVNOnly(normalize.SVNOnly, Normalization):
    svn = True
