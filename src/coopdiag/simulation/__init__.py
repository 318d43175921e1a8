"""coopdiag.simulation."""
