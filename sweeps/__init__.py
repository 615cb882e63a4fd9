"""Sweeps: the declarative YAML study specs, their expansion into run configs, and each run's
state given what a store holds."""
