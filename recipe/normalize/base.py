"""The normalization interface: which of the two scale remedies a run applies (the maths is in
recipe/normalize/__init__.py)."""

from __future__ import annotations

from typing import ClassVar

from recipe.options import Option


class Normalization(Option):
    svn: ClassVar[bool] = False  # SVN: the TD loss divided by the detached spread of Q_tot
    actor: ClassVar[bool] = False  # the actor-side remedy: BRAC's Q term scaled, AWR's advantage standardised
