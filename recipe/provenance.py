"""What produced a result: code version, library versions, dataset checksum."""

from __future__ import annotations

import functools
import platform
import subprocess
from importlib import metadata
from pathlib import Path

LIBRARIES = ("torch", "numpy", "pydantic", "pyarrow")


@functools.cache
def code_version() -> str:
    """git commit (with -dirty if tracked code differs from it) of the checkout this package runs
    from, else the package version. Changes under results/ do not count: a sweep into a committed
    store rewrites its tracked files, and that is not a change of code."""
    root = Path(__file__).resolve().parent.parent

    def git(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run(["git", *args], cwd=root, capture_output=True, text=True, timeout=5)

    try:
        out = git("describe", "--always", "--abbrev=12")
        if out.returncode == 0 and out.stdout.strip():
            dirty = git("diff", "--quiet", "HEAD", "--", ".", ":(exclude)results").returncode == 1
            return out.stdout.strip() + ("-dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        pass
    try:
        return metadata.version("marl-recipe")
    except metadata.PackageNotFoundError:
        return "unknown"


def provenance(dataset_checksum: str) -> dict[str, str]:
    libs = {}
    for name in LIBRARIES:
        try:
            libs[f"version_{name}"] = metadata.version(name)
        except metadata.PackageNotFoundError:
            libs[f"version_{name}"] = "absent"
    return {"code_version": code_version(), "dataset_checksum": dataset_checksum, "python": platform.python_version(), **libs}
