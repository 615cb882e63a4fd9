"""Value learning: one file per option behind `base.ValueLearning`."""
