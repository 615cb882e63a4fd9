"""What the command line's modules share: argument types, `key=value` overrides, and how values
and config errors are printed."""

from __future__ import annotations

import argparse
import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from pydantic import ValidationError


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


def config_error(exc: ValidationError) -> str:
    """pydantic's errors in one line, `field: message (got value)`, without its dump and URL."""
    parts = []
    for error in exc.errors():
        where = ".".join(str(x) for x in error["loc"])
        message = error["msg"].removeprefix("Value error, ")
        got = f" (got {error['input']!r})" if where and not isinstance(error.get("input"), dict) else ""
        parts.append(f"{where}: {message}{got}" if where else message)
    return "; ".join(parts)


def parse_overrides(pairs: list[str]) -> dict[str, str]:
    """`key=value` strings from the command line; pydantic coerces the values."""
    out: dict[str, str] = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise ValueError(f"expected key=value, got '{pair}'")
        out[key.strip()] = value.strip()
    return out
