"""Policy extraction: one file per option behind `base.Extraction`; each line below registers one."""

from recipe.extract import awr, brac, macflow, omiga  # noqa: F401
