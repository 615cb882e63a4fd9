"""The README's generated blocks: the design axes' options (from the registries, plugins of
$RECIPE_OPTIONS left out) and the code's layout (from the packages' files and their docstrings).
`python -m recipe.docs README.md` rewrites them in place; tests/test_docs.py fails while the README
and the code disagree. Each block sits between `<!-- NAME: generated ... -->` and `<!-- NAME: end -->`."""

from __future__ import annotations

import ast
import os
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("recipe", "sweeps", "jobs", "analysis")


def options_block() -> str:
    """One row per axis: each option's name (its figure label where it differs) and its own params."""
    from recipe.options import ALL, plugin_modules

    if plugin_modules():
        raise RuntimeError("RECIPE_OPTIONS is set: the README lists the package's own options; unset it")
    rows = ["| axis (`key=`) | options (label; own params) |", "|---|---|"]
    for axis, registry in ALL.items():
        cells = []
        for option in registry.options():
            label = registry.label(option.name)
            extra = [label] if label != option.name else []
            extra += [f"`{p.name}=`" for p in option.params]
            cells.append(f"`{option.name}`" + (f" ({'; '.join(extra)})" if extra else ""))
        rows.append(f"| {axis.replace('_', ' ')} (`{axis}=`) | {', '.join(cells)} |")
    return "\n".join(rows)


def _summary(path: Path) -> str:
    """A package's docstring, up to its first full stop."""
    doc = ast.get_docstring(ast.parse(path.read_text())) or ""
    first = " ".join(doc.split())
    return first.split(". ")[0].rstrip(".")


def layout_block() -> str:
    """Each package and sub-package with what its docstring says it is, and its modules."""
    lines = []
    for package in PACKAGES:
        for folder in sorted([ROOT / package, *((ROOT / package).glob("*/"))]):
            init = folder / "__init__.py"
            if not init.is_file():
                continue
            modules = ", ".join(sorted(p.name for p in folder.glob("*.py") if p.name != "__init__.py"))
            name = f"{folder.relative_to(ROOT)}/"
            for i, line in enumerate(textwrap.wrap(_summary(init) or "(no docstring)", 96) + textwrap.wrap(modules, 96)):
                lines.append(f"{name if i == 0 else '':<18}{line}")
    return "```\n" + "\n".join(lines) + "\n```"


BLOCKS = {"options": options_block, "layout": layout_block}


def _bounds(text: str, name: str) -> tuple[int, int]:
    begin = text.index(f"<!-- {name}: generated")
    return text.index("\n", begin) + 1, text.index(f"<!-- {name}: end -->")


def block_in(text: str, name: str) -> str:
    start, end = _bounds(text, name)
    return text[start:end].strip()


def rewrite(path: str | Path) -> None:
    file = Path(path)
    text = file.read_text()
    for name, make in BLOCKS.items():
        start, end = _bounds(text, name)
        text = text[:start] + make() + "\n" + text[end:]
    tmp = file.with_name(f".{file.name}.tmp")
    tmp.write_text(text)
    os.replace(tmp, file)


if __name__ == "__main__":
    rewrite(sys.argv[1] if len(sys.argv) > 1 else ROOT / "README.md")
