"""coopdiag.observers."""
