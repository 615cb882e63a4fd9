"""code_version: the commit of the checkout, -dirty only when code differs from it; code_changes:
what differs: tracked paths, untracked files under the packages (a new option file), and source
files imported from outside the checkout (a plugin in $RECIPE_OPTIONS), each in one hash."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import recipe.provenance


def _checkout(tmp_path: Path) -> Path:
    """A git checkout holding a copy of recipe/provenance.py and a committed results file."""
    root = tmp_path / "checkout"
    (root / "recipe").mkdir(parents=True)
    shutil.copy(recipe.provenance.__file__, root / "recipe" / "provenance.py")
    (root / "results").mkdir()
    (root / "results" / "part.parquet").write_text("rows")
    for args in (["init", "-q"], ["add", "."], ["-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "init"]):
        subprocess.run(["git", *args], cwd=root, check=True)
    return root


def _ask(root: Path, imports: str = "", path: str = "") -> dict:
    """code_version and code_changes of the copy, in a fresh process that imported only it (and `imports`)."""
    code = (
        "import importlib.util, json\n"
        f"{imports}\n"
        f"spec = importlib.util.spec_from_file_location('provenance_copy', {str(root / 'recipe' / 'provenance.py')!r})\n"
        "m = importlib.util.module_from_spec(spec); spec.loader.exec_module(m)\n"
        "print(json.dumps({'version': m.code_version(), **m.code_changes()}))\n"
    )
    env = {**os.environ, "PYTHONPATH": path}
    out = subprocess.run([sys.executable, "-c", code], cwd=root, env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def test_results_changes_are_not_dirty_but_code_changes_are(tmp_path):
    root = _checkout(tmp_path)
    commit = subprocess.run(["git", "rev-parse", "--short=12", "HEAD"], cwd=root, capture_output=True, text=True).stdout.strip()
    (root / "results" / "part.parquet").unlink()  # a compaction rewrote a committed store
    assert _ask(root)["version"] == commit
    with open(root / "recipe" / "provenance.py", "a") as f:
        f.write("\n# edited\n")
    assert _ask(root)["version"] == commit + "-dirty"


def test_a_dirty_version_names_its_changed_paths_and_hashes_its_diff(tmp_path):
    root = _checkout(tmp_path)
    assert _ask(root)["code_changes"] == "" and _ask(root)["code_diff_sha"] == ""
    (root / "results" / "part.parquet").write_text("rewritten")
    (root / "README.md").write_text("notes")  # untracked and outside the packages: not code
    assert _ask(root)["code_changes"] == ""
    source = (root / "recipe" / "provenance.py").read_text()
    (root / "recipe" / "provenance.py").write_text(source + "\n# edited\n")
    first = _ask(root)
    assert first["code_changes"] == "recipe/provenance.py" and len(first["code_diff_sha"]) == 12
    assert _ask(root) == first  # the same code, the same hash
    (root / "recipe" / "provenance.py").write_text(source + "\n# edited again\n")
    assert _ask(root)["code_diff_sha"] != first["code_diff_sha"]


def test_a_new_untracked_option_file_counts_and_its_edits_change_the_hash(tmp_path):
    root = _checkout(tmp_path)
    (root / "recipe" / "value").mkdir()
    option = root / "recipe" / "value" / "mine.py"  # how the README says to add an option
    option.write_text("SCALE = 1.0\n")
    first = _ask(root)
    assert first["code_changes"] == "recipe/value/mine.py" and first["version"].endswith("-dirty")
    option.write_text("SCALE = 2.0\n")
    assert _ask(root)["code_diff_sha"] != first["code_diff_sha"]
    (root / ".gitignore").write_text("recipe/value/mine.py\n")  # ignored files are not code that ran
    assert _ask(root)["code_changes"] == ""  # (.gitignore itself: untracked outside the packages)


def test_a_plugin_imported_from_outside_the_checkout_counts_by_path_and_hash(tmp_path):
    root = _checkout(tmp_path)
    plugins = tmp_path / "elsewhere"
    plugins.mkdir()
    (plugins / "my_options.py").write_text("import my_helper\n")
    (plugins / "my_helper.py").write_text("SCALE = 1.0\n")  # a file the plugin loads
    first = _ask(root, "import my_options", str(plugins))
    assert first["code_changes"] == f"outside:{plugins / 'my_helper.py'} outside:{plugins / 'my_options.py'}"
    (plugins / "my_helper.py").write_text("SCALE = 2.0\n")
    assert _ask(root, "import my_options", str(plugins))["code_diff_sha"] != first["code_diff_sha"]
    assert _ask(root)["code_changes"] == ""  # not imported: not what ran
