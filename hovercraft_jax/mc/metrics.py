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

__all__ = ["Metrics", "init_metrics", "update_metrics", "last_exceed_update"]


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
    the next state is finite; flips (n, 2): the held signs of (19)/(30) changed;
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
