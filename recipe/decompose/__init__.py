"""Value decomposition: one file per option behind `base.Decomposition`."""
