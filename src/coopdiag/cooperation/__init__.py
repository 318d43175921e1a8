"""coopdiag.cooperation."""
