"""What produced a result: code version, library versions, dataset checksum, CPU, BLAS and threads."""

from __future__ import annotations

import functools
import hashlib
import os
import platform
import subprocess
import sys
import sysconfig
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


PACKAGES = ("recipe", "sweeps", "jobs", "analysis")


def _loaded_files() -> set[Path]:
    """The source files of the modules this process has imported, outside Python's own and the
    installed libraries' folders (the checkout's, a plugin's in $RECIPE_OPTIONS and what it imports)."""
    installed = {Path(p).resolve() for p in (sys.prefix, sys.base_prefix, sys.exec_prefix, *sysconfig.get_paths().values())}
    out = set()
    for module in list(sys.modules.values()):
        file = getattr(module, "__file__", None)
        if not file or not file.endswith(".py") or not os.path.isfile(file):
            continue
        path = Path(file).resolve()
        if not any(path.is_relative_to(folder) for folder in installed):
            out.add(path)
    return out


@functools.cache
def code_changes() -> dict[str, str]:
    """What a -dirty version held beyond its commit, so that a reader can tell a README edit from a
    trainer edit, and two dirty runs that ran the same code from two that did not: the changed
    tracked paths, untracked files under the packages (a new option file) or imported from the
    checkout, and source files imported from outside it (`outside:<path>`, a plugin), with one hash
    over the diff and those files' contents. Both empty for a clean checkout with nothing outside."""
    loaded = _loaded_files()
    outside = sorted(p for p in loaded if not p.is_relative_to(ROOT))
    try:
        paths = _git("diff", "--name-only", "HEAD", "--", *CODE)
        diff = _git("diff", "--binary", "HEAD", "--", *CODE)
        others = _git("ls-files", "--others", "--exclude-standard", "-z", "--", *CODE)
    except (OSError, subprocess.SubprocessError):
        paths = diff = others = None
    changed, digest = [], hashlib.sha256()
    if paths is not None and paths.returncode == 0:
        changed = paths.stdout.split()
        digest.update(diff.stdout.encode())
        untracked = [f for f in others.stdout.split("\0") if f and (f.split("/")[0] in PACKAGES or (ROOT / f).resolve() in loaded)]
        for f in sorted(untracked):
            changed.append(f)
            digest.update(f.encode() + b"\0" + (ROOT / f).read_bytes())
    for path in outside:
        changed.append(f"outside:{path}")
        digest.update(str(path).encode() + b"\0" + path.read_bytes())
    if not changed:
        return {"code_changes": "", "code_diff_sha": ""}
    return {"code_changes": " ".join(changed), "code_diff_sha": digest.hexdigest()[:12]}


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
    return {
        "cpu_model": str(c["cpu_model"]),
        "cpu_units": str(c["cpu_units"]),
        "blas": blas(),
        "threads": str(torch.get_num_threads()),
        "niceness": str(os.nice(0)),  # a worker below normal priority gets a sliver of a busy core: its timings say so
    }


@functools.cache
def library_versions() -> dict[str, str]:
    """Once per process: each lookup scans the installed distributions (6 ms a run for the four, AMD EPYC)."""
    libs = {}
    for name in LIBRARIES:
        try:
            libs[f"version_{name}"] = metadata.version(name)
        except metadata.PackageNotFoundError:
            libs[f"version_{name}"] = "absent"
    return libs


def provenance(dataset_checksum: str) -> dict[str, str]:
    code = {"code_version": code_version(), **code_changes()}
    return {**code, "dataset_checksum": dataset_checksum, "python": platform.python_version(), **library_versions(), **machine()}
