"""Jobs: executors that run a sweep's run configs (serial, embedded or existing Ray cluster)."""

import recipe  # noqa: F401  (sets OMP_WAIT_POLICY before a worker's first torch import)
