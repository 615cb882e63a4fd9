"""`python -m recipe.cli`: the command line."""

import sys

from recipe.cli import main

sys.exit(main())
