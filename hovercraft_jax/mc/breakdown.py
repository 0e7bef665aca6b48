"""Breakdown of the ultimate bound as a level grows: the one definition that the Theorem 6
checker (claim 4) and the sweep figures (``[figures] breakdown = true``) both use.

A level is *broken* when fewer than :data:`BREAK_CONVERGED` of its vehicles converge
(converged: not diverged and window-max ‖e‖ below ``study.converge_bound``) — equivalently,
when the p90 of the window-max error over all vehicles reaches the converge bound.  Each
level is decided by a two-sided Clopper–Pearson interval on its converged fraction:
*broken* if the interval lies below the threshold, *intact* if it lies at or above it,
*undecided* otherwise.  The breakdown level a* is the smallest broken level.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .stats import clopper_pearson_interval

__all__ = ["BREAK_CONVERGED", "LEVEL_STATES", "level_state", "Breakdown", "breakdown_level"]

#: a level is broken when fewer than this fraction of its vehicles converge
BREAK_CONVERGED = 0.9
#: what :func:`level_state` returns
LEVEL_STATES = ("intact", "broken", "undecided")


def level_state(converged: int, n: int, *, prob: float = BREAK_CONVERGED, conf: float = 0.95) -> str:
    """``intact``, ``broken`` or ``undecided`` for ``converged`` of ``n`` vehicles: the two-sided
    ``conf`` Clopper–Pearson interval of the converged fraction against ``prob``."""
    if n < 1:
        return "undecided"
    low, high = clopper_pearson_interval(int(converged), int(n), conf)
    if low >= prob:
        return "intact"
    if high < prob:
        return "broken"
    return "undecided"


@dataclass(frozen=True)
class Breakdown:
    """The breakdown of one series of levels: ``a_star`` (smallest broken level, None if none),
    ``last_intact`` (largest level below a* that is intact and has only intact levels below
    it; None if none) and each level's state (:data:`LEVEL_STATES`)."""

    a_star: float | None
    last_intact: float | None
    states: tuple[str, ...]


def breakdown_level(
    levels: Sequence[float],
    converged: Sequence[int],
    n: Sequence[int],
    *,
    prob: float = BREAK_CONVERGED,
    conf: float = 0.95,
) -> Breakdown:
    """The :class:`Breakdown` of levels ``levels`` (any order; units of the level) with
    ``converged[i]`` of ``n[i]`` vehicles converged at ``levels[i]``.

    With 100 vehicles per level, 99 converged is intact and 80 is broken (fewer than 90 %
    converge, by the Clopper-Pearson interval of :func:`level_state`):

    ```pycon
    >>> from hovercraft_jax.mc import breakdown_level
    >>> b = breakdown_level([0.0, 0.1, 0.2, 0.3], [100, 99, 80, 20], [100] * 4)
    >>> b.a_star, b.last_intact, b.states
    (0.2, 0.1, ('intact', 'intact', 'broken', 'broken'))

    ```
    """
    lv = np.asarray(levels, float)
    order = np.argsort(lv)
    states = [level_state(int(converged[i]), int(n[i]), prob=prob, conf=conf) for i in range(lv.size)]
    a_star = next((float(lv[i]) for i in order if states[i] == "broken"), None)
    last = None
    for i in order:
        if states[i] != "intact" or (a_star is not None and lv[i] >= a_star):
            break
        last = float(lv[i])
    return Breakdown(a_star=a_star, last_intact=last, states=tuple(states))
