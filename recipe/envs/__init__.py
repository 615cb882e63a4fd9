"""Environments: one adapter per layout behind `base.MultiAgentEnv` (MA-MuJoCo, MPE, SMAX, the
two-step game, and the paper's recordings of MA-MuJoCo and MPE)."""
