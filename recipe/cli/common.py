"""What the command line's modules share: argument types and how values are printed."""

from __future__ import annotations

import argparse
import math


def _positive(text: str) -> int:
    """argparse type: an integer >= 1 (a bootstrap needs at least one resample)."""
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"give an integer >= 1 (got {text})")
    return value


def _jsonable(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if hasattr(value, "tolist"):
        return value.tolist()
    return value
