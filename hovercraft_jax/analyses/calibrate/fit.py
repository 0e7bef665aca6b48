"""Levenberg-Marquardt on the block-arrow normal equations of the multiple-shooting
residual, and the Gauss-Newton covariance.

Unknowns, in order: the 5 log-vehicle parameters ``q`` (:data:`~.problem.VEHICLE_KEYS`)
and the fan time constant ``ln tau`` (held unless the fan lag is fitted); 3 disturbance
components per log; then 6 initial-state values per window.  Each window's residuals
depend on its own 15 unknowns only (:func:`~.problem.window_terms`), so
``A = J^T J`` and ``g = J^T r`` are summed from 14 x 14 window blocks into block-arrow
form; held unknowns are dropped from the solve (their columns are left out), the rest
solve ``(A + mu diag A) step = -g`` (damping ``mu`` adapted on the cost) by eliminating
each window's 6 x 6 initial-state block (the Schur complement), so the dense part is only
the few vehicle and disturbance unknowns.  A lower bound (the fan time constant's) is kept by
projection.

The covariance of the free vehicle and disturbance unknowns is ``S^-1 s^2``, ``S`` the
Schur complement (their covariance with the initial states marginalised out), with
``s^2 = cost / (N - p)`` (the residual variance factor; 1 when the camera-noise levels
are right).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .problem import DISTURBANCE_KEYS, VEHICLE_KEYS, ResidualSettings, Windows, window_terms

__all__ = ["Layout", "Normal", "FitResult", "layout", "normal_equations", "levenberg_marquardt", "covariance"]

#: relative cost decrease (actual, or predicted by the Gauss-Newton model) below which the
#: iteration has converged (float32 residuals resolve about 1e-7 of the cost)
RTOL = 1e-7
#: most Levenberg-Marquardt iterations
MAX_ITER = 60
#: most damping increases within one iteration
MAX_REJECT = 8


@dataclass(frozen=True)
class Layout:
    """Where each unknown lives: the vehicle block (``n_vehicle``: 5 and ``ln tau``),
    ``n_logs`` logs' disturbances, then every window's initial state; ``local`` (K, L): the
    global index of each window's L unknowns (initial state, vehicle block, its log's
    disturbance)."""

    n_logs: int
    n_windows: int
    local: np.ndarray
    n_vehicle: int = len(VEHICLE_KEYS) + 1

    @property
    def n_global(self) -> int:
        """Vehicle and disturbance unknowns (the first ones)."""
        return self.n_vehicle + len(DISTURBANCE_KEYS) * self.n_logs

    @property
    def size(self) -> int:
        """All unknowns."""
        return self.n_global + 6 * self.n_windows

    def disturbance(self, log: int) -> slice:
        """The slice of log ``log``'s disturbance (dx, dy, dtheta)."""
        a = self.n_vehicle + len(DISTURBANCE_KEYS) * log
        return slice(a, a + len(DISTURBANCE_KEYS))

    def initial(self, window: int) -> slice:
        """The slice of window ``window``'s initial state."""
        a = self.n_global + 6 * window
        return slice(a, a + 6)


def layout(win: Windows, n_logs: int) -> Layout:
    """The :class:`Layout` of the windows ``win`` of ``n_logs`` logs."""
    nv, nd = len(VEHICLE_KEYS) + 1, len(DISTURBANCE_KEYS)
    G = nv + nd * n_logs
    K = win.count
    local = np.concatenate(
        [
            G + 6 * np.arange(K)[:, None] + np.arange(6)[None, :],
            np.broadcast_to(np.arange(nv), (K, nv)),
            nv + nd * win.log[:, None] + np.arange(nd)[None, :],
        ],
        axis=1,
    )
    return Layout(n_logs=n_logs, n_windows=K, local=local, n_vehicle=nv)


@dataclass(frozen=True)
class Normal:
    """The normal equations ``A = J^T J``, ``g = J^T r`` in block-arrow form: the global
    block ``Agg`` (G, G) and ``gg`` (G,), the coupling ``C`` (K, G, 6) of the globals with
    each window's initial state, the windows' blocks ``B`` (K, 6, 6) and ``gw`` (K, 6)."""

    Agg: np.ndarray
    gg: np.ndarray
    C: np.ndarray
    B: np.ndarray
    gw: np.ndarray

    def schur(self, free: np.ndarray, mu: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """With Marquardt damping ``mu``: the Schur complement ``S`` of the free globals, the
        windows' damped inverse blocks and the free coupling ``(S, Binv, Cf)``."""
        B = self.B + mu * np.einsum("kij,ij->kij", self.B, np.eye(6))
        Binv = np.linalg.inv(B)
        Cf = self.C[:, free, :]
        A = self.Agg[np.ix_(free, free)]
        A = A + mu * np.diag(np.diag(A))
        S = A - np.einsum("kgi,kij,khj->gh", Cf, Binv, Cf)
        return S, Binv, Cf


def normal_equations(lay: Layout, JtJ: np.ndarray, Jtr: np.ndarray) -> Normal:
    """Assemble :class:`Normal` from the windows' blocks (K, L, L) and (K, L)."""
    G, K = lay.n_global, lay.n_windows
    gidx = lay.local[:, 6:]  # the global index of each window's vehicle and disturbance unknowns
    Agg = np.zeros((G, G))
    np.add.at(Agg, (gidx[:, :, None], gidx[:, None, :]), JtJ[:, 6:, 6:])
    gg = np.zeros(G)
    np.add.at(gg, gidx, Jtr[:, 6:])
    C = np.zeros((K, G, 6))
    np.add.at(C, (np.arange(K)[:, None], gidx), JtJ[:, 6:, :6])
    return Normal(Agg=Agg, gg=gg, C=C, B=JtJ[:, :6, :6].copy(), gw=Jtr[:, :6].copy())


@dataclass(frozen=True)
class FitResult:
    """A converged fit: all unknowns ``theta``, the free mask, the cost (sum of squared
    weighted residuals), the weighted residuals (K, W*3), the normal equations at the
    solution, the number of valid residuals, iterations and whether it converged."""

    theta: np.ndarray
    free: np.ndarray
    cost: float
    residuals: np.ndarray
    normal: Normal
    n_residuals: int
    iterations: int
    converged: bool


def _step(nrm: Normal, gfree: np.ndarray, mu: float) -> tuple[np.ndarray, np.ndarray, float]:
    """The damped Gauss-Newton step of the free globals and of every window's initial state,
    and the cost decrease the Gauss-Newton model predicts for it."""
    S, Binv, Cf = nrm.schur(gfree, mu)
    gg = nrm.gg[gfree]
    rhs = -gg + np.einsum("kgi,kij,kj->g", Cf, Binv, nrm.gw)
    try:
        dg = np.linalg.solve(S, rhs)
    except np.linalg.LinAlgError:  # an unknown the logs do not touch: the least-norm step
        dg = np.linalg.lstsq(S, rhs, rcond=None)[0]
    dw = -np.einsum("kij,kj->ki", Binv, nrm.gw + np.einsum("kgi,g->ki", Cf, dg))
    gd = gg @ dg + np.sum(nrm.gw * dw)
    quad = (
        dg @ nrm.Agg[np.ix_(gfree, gfree)] @ dg
        + 2 * np.einsum("g,kgi,ki->", dg, Cf, dw)
        + np.einsum("ki,kij,kj->", dw, nrm.B, dw)
    )
    return dg, dw, float(-gd - 0.5 * quad)


def levenberg_marquardt(
    theta0: np.ndarray,
    free: np.ndarray,
    win: Windows,
    lay: Layout,
    residual: ResidualSettings | None = None,
    *,
    lower: np.ndarray | None = None,
    progress: Callable[[int, float], None] | None = None,
    **fields: Any,
) -> FitResult:
    """Minimise the weighted squared residuals of ``residual``'s settings (``residual.lag``: fans
    with the lag ``tau``, else ideal, and ``ln tau`` must be held) over the ``free`` globals (every
    window's initial state is free) from ``theta0``; ``lower`` (G,): lower bounds of the globals
    (``-inf``: none), kept by projection: a global at its bound whose gradient points past it is
    held for that step, any other step that would cross it stops at it.  ``fields``: the
    settings by name (``m=..., l=..., sigma=..., substeps=...``, the call form before
    :class:`~.problem.ResidualSettings`), applied over ``residual``."""
    if residual is None:
        residual = ResidualSettings(**fields)
    elif fields:
        residual = dataclasses.replace(residual, **fields)
    kw = dataclasses.asdict(residual)  # the keywords of window_terms
    theta = np.asarray(theta0, float).copy()
    free = np.asarray(free, bool).copy()
    free[lay.n_global :] = True
    G = lay.n_global
    low = np.full(G, -np.inf) if lower is None else np.asarray(lower, float)
    theta[:G] = np.maximum(theta[:G], low)
    n_res = int(3 * win.mask.sum())

    def terms(th: np.ndarray) -> tuple[float, np.ndarray, Normal]:
        r, JtJ, Jtr = window_terms(th[lay.local], win, **kw)
        return float(np.sum(r**2)), r, normal_equations(lay, JtJ, Jtr)

    cost, r, nrm = terms(theta)
    mu, converged, it = 1e-3, False, 0
    for it in range(1, MAX_ITER + 1):
        improved, predicted = False, 0.0
        # a global at its lower bound that the gradient pushes further down is held this step
        gfree = free[:G] & ~((theta[:G] <= low) & (nrm.gg > 0))
        for _ in range(MAX_REJECT):
            dg, dw, predicted = _step(nrm, gfree, mu)
            if predicted < RTOL * cost:
                break  # the model promises nothing more: converged
            trial = theta.copy()
            trial[:G][gfree] += dg
            trial[:G] = np.maximum(trial[:G], low)
            trial[G:] += dw.reshape(-1)
            c_t, r_t, n_t = terms(trial)
            if np.isfinite(c_t) and c_t < cost:
                improved = True
                break
            mu *= 10.0
        if not improved:
            converged = predicted < RTOL * cost or mu >= 1e6  # no step lowers the cost
            break
        drop = (cost - c_t) / max(cost, 1e-300)
        theta, cost, r, nrm = trial, c_t, r_t, n_t
        mu = max(mu / 10.0, 1e-9)
        if progress is not None:
            progress(it, cost)
        if drop < RTOL:
            converged = True
            break
    return FitResult(
        theta=theta,
        free=free,
        cost=cost,
        residuals=r,
        normal=nrm,
        n_residuals=n_res,
        iterations=it,
        converged=converged,
    )


def covariance(fit: FitResult, lay: Layout) -> np.ndarray:
    """Gauss-Newton covariance (G, G) of the global unknowns, the windows' initial states
    marginalised out (held ones: zero rows and columns): ``S_free^-1 cost / (N - p)``,
    ``S`` the Schur complement of the initial-state blocks in ``J^T J``."""
    G = lay.n_global
    gfree = fit.free[:G]
    p = int(fit.free.sum())
    s2 = fit.cost / max(fit.n_residuals - p, 1)
    S, _, _ = fit.normal.schur(gfree)
    cov = np.zeros((G, G))
    w, V = np.linalg.eigh(S)
    null = w <= 1e-12 * max(float(w.max(initial=0.0)), 1e-300)
    inv = (V[:, ~null] / w[~null]) @ V[:, ~null].T
    if null.any():  # directions the logs do not inform: infinite variance, so the rules hold them
        touched = np.any(np.abs(V[:, null]) > 1e-6, axis=1)
        inv[touched, :] = np.nan
        inv[:, touched] = np.nan
        inv[touched, touched] = np.inf
    cov[np.ix_(gfree, gfree)] = inv * s2
    return cov
