"""Drivers: per-frame shape coefficients from some input (placeholder, filled in next)."""
