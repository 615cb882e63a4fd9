"""code_version: the commit of the checkout, -dirty only when tracked code differs from it."""

import importlib.util
import shutil
import subprocess
from pathlib import Path

import recipe.provenance


def _checkout(tmp_path: Path) -> Path:
    """A git checkout holding a copy of recipe/provenance.py and a committed results file."""
    (tmp_path / "recipe").mkdir()
    shutil.copy(recipe.provenance.__file__, tmp_path / "recipe" / "provenance.py")
    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "part.parquet").write_text("rows")
    for args in (["init", "-q"], ["add", "."], ["-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "init"]):
        subprocess.run(["git", *args], cwd=tmp_path, check=True)
    return tmp_path


def _code_version(root: Path) -> str:
    spec = importlib.util.spec_from_file_location("provenance_copy", root / "recipe" / "provenance.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.code_version()


def test_results_changes_are_not_dirty_but_code_changes_are(tmp_path):
    root = _checkout(tmp_path)
    commit = subprocess.run(["git", "rev-parse", "--short=12", "HEAD"], cwd=root, capture_output=True, text=True).stdout.strip()
    (root / "results" / "part.parquet").unlink()  # a compaction rewrote a committed store
    assert _code_version(root) == commit
    with open(root / "recipe" / "provenance.py", "a") as f:
        f.write("\n# edited\n")
    assert _code_version(root) == commit + "-dirty"
