"""Sweeps: the declarative YAML study specs, their expansion into run configs, and plans against
the results store (the sweep issue fills this)."""
