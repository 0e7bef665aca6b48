"""Paired comparisons of a sweep's cells (``study.paired``): the rows of ``paired.csv``.

With ``study.paired = [names]`` the cells that differ only on those axes draw the same vehicles
(:meth:`~.parse.Study.key_indices`).  Each cell whose paired values are not all the first ones
is compared with its reference cell (:meth:`~.parse.Study.paired_reference`: the same other
values, every paired axis at its first value): the difference cell - reference of the p50 and the
p90 of ``ult`` (window-max ``||e||`` [m]) over the pairs, with a paired-bootstrap 95 % interval
(:func:`~hovercraft_jax.mc.paired_quantile_diff`).  The pairs: vehicles ``0 .. min(n_cell,
n_reference) - 1`` (adaptive cells may have different counts) that diverged in neither cell.  The
bootstrap of each row draws from ``rng_from_seed(study seed, PAIRED_STREAM, cell)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..mc import paired_quantile_diff
from ..mc.stats import rng_from_seed
from .parse import Study

__all__ = ["PAIRED_STREAM", "PAIRED_QUANTILES", "PAIRED_COLUMNS", "PairedRow", "paired_rows"]

#: the stream tag of the paired bootstrap's Generator (after the study seed; then the cell)
PAIRED_STREAM = 0x5041  # "PA"
#: the quantiles compared, and the bootstrap's resamples and confidence
PAIRED_QUANTILES = (0.5, 0.9)
N_BOOT = 2000
CONF = 0.95
#: the columns of ``paired.csv`` after the swept values
PAIRED_COLUMNS = (
    "cell",
    "reference_cell",
    "pairs",
    "diff_p50",
    "diff_p50_low",
    "diff_p50_high",
    "diff_p90",
    "diff_p90_low",
    "diff_p90_high",
)


@dataclass(frozen=True)
class PairedRow:
    """One row of ``paired.csv``: cell, its reference cell, the pairs kept, and the differences
    (cell - reference) of p50 and p90 of ``ult`` [m] with their interval ends."""

    cell: int
    reference_cell: int
    pairs: int
    diff_p50: float
    diff_p50_low: float
    diff_p50_high: float
    diff_p90: float
    diff_p90_low: float
    diff_p90_high: float

    def values(self) -> tuple[int | float, ...]:
        return tuple(getattr(self, c) for c in PAIRED_COLUMNS)


def paired_rows(study: Study, results: dict[int, dict[str, np.ndarray]]) -> list[PairedRow]:
    """The ``paired.csv`` rows of a finished sweep (``results``: every cell's per-vehicle arrays),
    in cell order; empty without ``study.paired``."""
    rows = []
    for i in range(len(study.cell_values())):
        r = study.paired_reference(i)
        if r is None:
            continue
        a, b = results[r], results[i]
        m = min(a["ult"].shape[0], b["ult"].shape[0])
        keep = ~np.asarray(a["diverged"][:m], bool) & ~np.asarray(b["diverged"][:m], bool)
        d = paired_quantile_diff(
            a["ult"][:m],
            b["ult"][:m],
            PAIRED_QUANTILES,
            rng=rng_from_seed(study.settings.seed, PAIRED_STREAM, i),
            keep=keep,
            n_boot=N_BOOT,
            conf=CONF,
        )
        vals = [float(x) for j in range(len(PAIRED_QUANTILES)) for x in (d.estimate[j], d.low[j], d.high[j])]
        rows.append(PairedRow(i, r, d.pairs, *vals))
    return rows
