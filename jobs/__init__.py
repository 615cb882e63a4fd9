"""Jobs: executors that run a sweep's run configs (serial, embedded or existing Ray cluster) (the sweep issue fills this)."""
