"""coopdiag.diagnosis."""
