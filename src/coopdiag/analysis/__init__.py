"""coopdiag.analysis."""
