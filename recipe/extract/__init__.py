"""Policy extraction: one loss function per option."""
