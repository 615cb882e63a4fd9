"""A named task on an existing adapter from outside the package: one declaration, in a module named
in $RECIPE_OPTIONS (tests/test_task_declarations.py)."""

from recipe.tasks import declare_mamujoco

declare_mamujoco("2walker", "Walker2d", "2x3")
