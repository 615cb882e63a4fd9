"""svn: SVN on the critic plus the actor-side remedy (the paper's default for mix)."""

from recipe import normalize
from recipe.normalize.base import Normalization


class SVN(normalize.SVN, Normalization):
    svn, actor = True, True
