"""`python benchmarks/bench.py ...` is `recipe bench ...`: the benchmark lives in the package
(recipe/bench.py), so the installed command needs no checkout."""

import sys

from recipe.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", *sys.argv[1:]]))
