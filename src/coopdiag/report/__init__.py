"""coopdiag.report."""
