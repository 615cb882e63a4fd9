"""What produced a result: code version, library versions, dataset checksum, CPU, BLAS and threads."""

from __future__ import annotations

import functools
import hashlib
import platform
import subprocess
from importlib import metadata
from pathlib import Path

LIBRARIES = ("torch", "numpy", "pydantic", "pyarrow")
ROOT = Path(__file__).resolve().parent.parent


def _git(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, timeout=5)


CODE = (".", ":(exclude)results")  # changes under results/ are not code: a sweep into a committed store rewrites it


@functools.cache
def code_version() -> str:
    """git commit (with -dirty if tracked code differs from it) of the checkout this package runs
    from, else the package version."""
    try:
        out = _git("describe", "--always", "--abbrev=12")
        if out.returncode == 0 and out.stdout.strip():
            return out.stdout.strip() + ("-dirty" if code_changes()["code_changes"] else "")
    except (OSError, subprocess.SubprocessError):
        pass
    try:
        return metadata.version("marl-recipe")
    except metadata.PackageNotFoundError:
        return "unknown"


@functools.cache
def code_changes() -> dict[str, str]:
    """What a -dirty version held beyond its commit: the changed tracked paths and a hash of the
    diff, so that a reader can tell a README edit from a trainer edit, and two dirty runs that ran
    the same code from two that did not. Both empty for a clean checkout or outside git."""
    try:
        paths = _git("diff", "--name-only", "HEAD", "--", *CODE)
        diff = _git("diff", "--binary", "HEAD", "--", *CODE)
    except (OSError, subprocess.SubprocessError):
        return {"code_changes": "", "code_diff_sha": ""}
    if paths.returncode != 0 or not paths.stdout.strip():
        return {"code_changes": "", "code_diff_sha": ""}
    return {"code_changes": " ".join(paths.stdout.split()), "code_diff_sha": hashlib.sha256(diff.stdout.encode()).hexdigest()[:12]}


@functools.cache
def blas() -> str:
    """The BLAS torch's matmuls run on (MKL, OpenBLAS, ...), as torch's build reports it."""
    import torch

    for line in torch.__config__.show().splitlines():
        for key in ("BLAS_INFO=", "LAPACK_INFO="):
            if key in line:
                return line.split(key, 1)[1].split(",")[0].strip()
    return "unknown"


def machine() -> dict[str, str]:
    """The CPU and BLAS a run computed on, and its threads: results reproduce bit for bit only on
    the same CPU kind with the same threads (the README says by how much they differ across kinds)."""
    import torch

    from recipe.machine import cpu

    c = cpu()
    return {"cpu_model": str(c["cpu_model"]), "cpu_units": str(c["cpu_units"]), "blas": blas(), "threads": str(torch.get_num_threads())}


def provenance(dataset_checksum: str) -> dict[str, str]:
    libs = {}
    for name in LIBRARIES:
        try:
            libs[f"version_{name}"] = metadata.version(name)
        except metadata.PackageNotFoundError:
            libs[f"version_{name}"] = "absent"
    code = {"code_version": code_version(), **code_changes()}
    return {**code, "dataset_checksum": dataset_checksum, "python": platform.python_version(), **libs, **machine()}
