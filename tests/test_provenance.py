"""code_version: the commit of the checkout, -dirty only when tracked code differs from it;
code_changes: what differs."""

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


def _copy(root: Path):
    """A fresh import of the copy (its functools caches empty)."""
    spec = importlib.util.spec_from_file_location("provenance_copy", root / "recipe" / "provenance.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _code_version(root: Path) -> str:
    return _copy(root).code_version()


def test_results_changes_are_not_dirty_but_code_changes_are(tmp_path):
    root = _checkout(tmp_path)
    commit = subprocess.run(["git", "rev-parse", "--short=12", "HEAD"], cwd=root, capture_output=True, text=True).stdout.strip()
    (root / "results" / "part.parquet").unlink()  # a compaction rewrote a committed store
    assert _code_version(root) == commit
    with open(root / "recipe" / "provenance.py", "a") as f:
        f.write("\n# edited\n")
    assert _code_version(root) == commit + "-dirty"


def test_a_dirty_version_names_its_changed_paths_and_hashes_its_diff(tmp_path):
    root = _checkout(tmp_path)
    assert _copy(root).code_changes() == {"code_changes": "", "code_diff_sha": ""}
    (root / "results" / "part.parquet").write_text("rewritten")
    (root / "README.md").write_text("notes")  # untracked: not in the commit, not a change of it
    assert _copy(root).code_changes()["code_changes"] == ""
    source = (root / "recipe" / "provenance.py").read_text()
    (root / "recipe" / "provenance.py").write_text(source + "\n# edited\n")
    first = _copy(root).code_changes()
    assert first["code_changes"] == "recipe/provenance.py" and len(first["code_diff_sha"]) == 12
    assert _copy(root).code_changes() == first  # the same code, the same hash
    (root / "recipe" / "provenance.py").write_text(source + "\n# edited again\n")
    assert _copy(root).code_changes()["code_diff_sha"] != first["code_diff_sha"]
