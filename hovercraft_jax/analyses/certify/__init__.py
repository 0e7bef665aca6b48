"""A certified ultimate bound, built from sound parts: :mod:`.interval` (float64 interval
arithmetic with outward rounding, the enclosures of ``sin``, ``cos``, ``sqrt``, ``exp``, and the
mean-value form)."""

from .interval import TRANSCENDENTAL_ULPS, FloatInterval, icos, iexp, ihull, isin, isqr, isqrt, mean_value

__all__ = ["TRANSCENDENTAL_ULPS", "FloatInterval", "icos", "iexp", "ihull", "isin", "isqr", "isqrt", "mean_value"]
