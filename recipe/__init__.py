"""marl-recipe: the trainer core. See README.md."""

import os

# libgomp's idle threads spin by default; on cores shared with other work (a laptop, two workers on
# two cores) the spinning took most of a small run's speed (docs/speed.md has the measurement).
# Read once, when torch loads libgomp, so it is set here, before any module of ours imports torch.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
