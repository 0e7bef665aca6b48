"""Rare-event tails: ``P(window-max ||e|| > B)`` by subset simulation.

``subset`` (generic subset simulation with pCN moves over a standard-normal vector and
its estimate, cov and interval), ``coverage`` (the interval's coverage measured on a
closed-form tail), ``run`` (study cells: the performance function of a cell's vehicles,
crude Monte Carlo, typed results and files).
"""

from .coverage import Coverage, gaussian_coverage, linear_performance
from .subset import (
    SubsetOptions,
    SubsetRun,
    TailEstimate,
    chain_gamma,
    lognormal_interval,
    replicate_estimate,
    subset_simulation,
    tail_estimate,
)

__all__ = [
    "Coverage",
    "gaussian_coverage",
    "linear_performance",
    "SubsetOptions",
    "SubsetRun",
    "TailEstimate",
    "chain_gamma",
    "lognormal_interval",
    "replicate_estimate",
    "subset_simulation",
    "tail_estimate",
]
