"""The README a newcomer reads: its generated blocks (the options, from the registries; the layout,
from the packages) are what the code says, its links resolve, and it stays short (the long form
lives in docs/)."""

from __future__ import annotations

import re
from pathlib import Path

from recipe.docs import BLOCKS, block_in

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def test_the_generated_blocks_are_what_the_code_says():
    for name, make in BLOCKS.items():
        assert block_in(README, name) == make().strip(), f"README's {name} block is stale: run `python -m recipe.docs README.md`"


def test_the_readme_is_short_and_its_local_links_resolve():
    assert len(README.splitlines()) <= 350
    for page in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", page.read_text()):
            if not target.startswith(("http://", "https://")):
                assert (page.parent / target).exists(), f"{page.name}: link to {target} does not resolve"


def test_the_options_block_names_every_registered_option():
    from recipe.options import ALL

    block = block_in(README, "options")
    assert all(f"`{name}`" in block for registry in ALL.values() for name in registry.names())


def test_every_command_and_subcommand_prints_its_help(capsys):
    """`recipe --help` and each command's (a '%' in a help string made argparse raise)."""
    import pytest

    from recipe.cli import main

    def helped(*words: str) -> str:
        with pytest.raises(SystemExit) as done:
            main([*words, "--help"])
        assert done.value.code == 0, words
        return capsys.readouterr().out

    commands = re.search(r"\{([a-z,]+)\}", helped()).group(1).split(",")
    assert "train" in commands and "sweep" in commands
    for command in commands:
        found = re.search(r"\{([a-z_,]+)\}", helped(command))
        for sub in found.group(1).split(",") if found else []:
            helped(command, sub)
