"""coopdiag.io."""
