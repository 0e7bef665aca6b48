"""Streaming per-vehicle metrics: O(1) summaries updated at every control sample.

One implementation serves the Monte Carlo engine (:mod:`hovercraft_jax.mc.engine`) and
the worst-case search (:mod:`hovercraft_jax.analyses.worstcase`).  The update takes
per-vehicle vectors (any batch layout), so it does not care how the step was vmapped.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from ..core.control_law import gain_names, law_of, own_gains
from .cell import GAIN_FIELDS

__all__ = [
    "Metrics",
    "init_metrics",
    "update_metrics",
    "last_exceed_update",
    "BAD_COMMANDS",
    "fill_missing",
    "gain_columns",
]


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Metrics:
    """O(1) per-vehicle summaries carried through the scan.

    ult: max ||e|| over the window [m]; sum_e, sum_e2: sums of ||e|| and ||e||^2 over the
    window; theta_max: max |wrap(theta - theta_d)| over the window [rad];
    last_exceed (T,): last sample time with ||e|| > threshold (-1: never) [s];
    last_exceed_theta (A,): same for the orientation error; switches (2,): sign
    changes of u1 and of u2 in the window; diverged: 1 once the state went
    non-finite or ||e|| > cap (the vehicle is then frozen); t_diverged [s].
    """

    ult: jax.Array
    sum_e: jax.Array
    sum_e2: jax.Array
    theta_max: jax.Array
    last_exceed: jax.Array
    last_exceed_theta: jax.Array
    switches: jax.Array
    diverged: jax.Array
    t_diverged: jax.Array


def init_metrics(n: int, n_thr: int, n_ang: int, dtype: Any) -> Metrics:
    z = jnp.zeros((n,), dtype)
    return Metrics(
        ult=z,
        sum_e=z,
        sum_e2=z,
        theta_max=z,
        last_exceed=jnp.full((n, n_thr), -1.0, dtype),
        last_exceed_theta=jnp.full((n, n_ang), -1.0, dtype),
        switches=jnp.zeros((n, 2), jnp.int32),
        diverged=jnp.zeros((n,), jnp.bool_),
        t_diverged=jnp.full((n,), -1.0, dtype),
    )


def last_exceed_update(
    last: jax.Array, t: jax.Array, values: jax.Array, live: jax.Array, thresholds: jax.Array
) -> jax.Array:
    """A last-exceedance grid ``last`` (n, T) after a block of samples at times ``t`` (B,)
    [s], later than every time already in ``last``: for each threshold the latest ``t`` at
    which a live ``values`` (B, n) exceeded it (``live`` (B, n)), else unchanged.

    Exact for any block length (``B = 1``: the per-sample update); a longer block touches
    the grid once per block instead of once per sample, which is what makes it cheap."""
    out = last
    for b in range(values.shape[0]):  # B is static: one fused elementwise kernel over (n, T)
        hit = live[b][:, None] & (values[b][:, None] > thresholds[None, :])
        out = jnp.where(hit, t[b], out)  # later samples overwrite earlier ones
    return out


def update_metrics(
    m: Metrics,
    *,
    t: Any,
    e: jax.Array,
    th: jax.Array,
    state_ok: jax.Array,
    flips: jax.Array,
    thresholds: jax.Array | None,
    angle_thresholds: jax.Array | None,
    transient: Any,
    cap: Any,
) -> Metrics:
    """The metrics after one sample at time ``t`` [s].

    e (n,): ||e|| [m] and th (n,): |wrap(theta - theta_d)| [rad] at ``t``; state_ok (n,):
    the next state is finite; flips (n, 2): the law's switch signals changed (the signals
    ``sign_u1``/``sign_u2`` when it gives them, the paper's: the held signs of (19)/(30); else
    its fan commands, :func:`~hovercraft_jax.core.control_law.switch_signals`);
    thresholds (T,) [m], angle_thresholds (A,) [rad] (``None``: the grids are left as they
    are, for a caller that updates them per block with :func:`last_exceed_update`); the
    window is ``t >= transient``; ``e > cap`` [m] or a non-finite state marks the vehicle
    diverged from ``t`` on.
    """
    alive = ~m.diverged
    live = alive & state_ok & jnp.isfinite(e) & ~(e > cap)  # not diverged before, nor at this sample
    win = (t >= transient) & live
    newly = alive & ~live
    t_arr = jnp.asarray(t, e.dtype)[None]
    last, last_th = m.last_exceed, m.last_exceed_theta
    if thresholds is not None:
        last = last_exceed_update(last, t_arr, e[None], live[None], thresholds)
    if angle_thresholds is not None:
        last_th = last_exceed_update(last_th, t_arr, th[None], live[None], angle_thresholds)
    return Metrics(
        ult=jnp.where(win, jnp.maximum(m.ult, e), m.ult),
        sum_e=jnp.where(win, m.sum_e + e, m.sum_e),
        sum_e2=jnp.where(win, m.sum_e2 + e * e, m.sum_e2),
        theta_max=jnp.where(win, jnp.maximum(m.theta_max, th), m.theta_max),
        last_exceed=last,
        last_exceed_theta=last_th,
        switches=m.switches + (win[:, None] & flips).astype(jnp.int32),
        diverged=~live,  # = diverged before, or at this sample
        t_diverged=jnp.where(newly, t, m.t_diverged),
    )


#: the per-vehicle count of samples whose commands left a plugin law's declared set
BAD_COMMANDS = "bad_commands"


def fill_missing(results: list[dict[str, np.ndarray]]) -> list[dict[str, np.ndarray]]:
    """Cells' per-vehicle results with the keys of every one: a key a cell lacks (a plugin law's own
    gains beside a built-in law's ``gains.*``, :data:`BAD_COMMANDS` of a plugin that kept to its
    set) is filled for its vehicles with NaN (floats), 0 (integers) or False (bools), shaped as in
    the first cell that has it.  Cells that share their keys come back as they are."""
    keys = list(dict.fromkeys(k for r in results for k in r))
    out = []
    for r in results:
        n = len(next(iter(r.values())))
        full = dict(r)
        for k in keys:
            if k not in r:
                like = next(o[k] for o in results if k in o)
                fill = np.nan if np.issubdtype(like.dtype, np.inexact) else (False if like.dtype == bool else 0)
                full[k] = np.full((n, *like.shape[1:]), fill, like.dtype)
        out.append(full)
    return out


def gain_columns(controller: str) -> tuple[tuple[str, str], ...]:
    """``(result column, gain field)`` of the drawn gains a cell's results hold: ``gains.NAME``
    of :data:`~.draws.GAIN_FIELDS` for a law on :class:`~..core.params.Gains` (the built-in ones),
    ``controller_gains.NAME`` of every gain of a plugin with gains of its own."""
    if not own_gains(controller):
        return tuple((f"gains.{n}", n) for n in GAIN_FIELDS)
    return tuple((f"controller_gains.{n}", n) for n in gain_names(law_of(controller)))
