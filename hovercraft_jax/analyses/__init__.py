"""Analyses built on the studies and the Monte Carlo engine: Theorem 6 checks, the
worst-case search, robust gain tuning, the benchmark and the general-trajectory data.
They return data (frozen dataclasses, arrays); the figures and the printing are the CLI's
business."""
