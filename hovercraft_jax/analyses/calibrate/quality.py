"""Is the fit *good*? A pre-registered rule on the residuals: whiteness (Ljung-Box) per pose
component per log, and, when the user gives the camera noise, the residual RMS against it.

Multiple-shooting residuals are not white even under the correct model: each window's
fitted initial state (and the global parameters) remove a smooth part of the noise, so the
residuals of a window are ``(I - H) e`` with ``H`` the hat matrix of the linearised fit, and
their lag-k autocorrelation is pulled to about ``-(unknowns per window) / (rows per window)``
(about -0.03 for 4 s windows at 25 Hz: on 60 s logs of a correct model the plain Ljung-Box
statistic sits near the p = 0.01 threshold).  The test therefore compares each lag's sample
autocorrelation with the one a correct model's residuals have by construction,

    rho0_k = -sum_t H[t, t+k] / (n - sum_t H[t, t])          (per channel, white noise e),

and forms the Ljung-Box statistic of the difference,
``Q = n (n + 2) sum_k (rho_k - rho0_k)^2 / n_k`` (``n_k`` the pairs at lag k within a
segment), compared with ``chi2(WHITENESS_LAGS)``.  ``H`` comes from the fit's own
Jacobian: within a window ``J_w B^-1 J_w^T`` (its initial state), plus for every pair the
global part ``G S^-1 G^T`` (``S`` the Schur complement, ``G`` the global Jacobian rows
with the window's initial state eliminated).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.stats import chi2

from .fit import FitResult, Layout
from .problem import Windows

__all__ = [
    "WHITENESS_LAGS",
    "WHITENESS_P",
    "RMS_LIMIT",
    "QUALITY_RULE",
    "Whiteness",
    "Quality",
    "whiteness",
    "judge",
]

#: lags 1..this of the Ljung-Box test (0.04-0.4 s at 25 Hz: the time scale of the fans and drags)
WHITENESS_LAGS = 10
#: a pose component of a log whose whiteness p-value is below this fails (one test per component per log)
WHITENESS_P = 0.01
#: with ``--camera-noise``: a residual RMS above this multiple of the given noise fails
RMS_LIMIT = 1.5
#: the rule, as the files state it
QUALITY_RULE = (
    f"poor if, for any log and pose component (x, y, theta), the Ljung-Box test over lags 1-{WHITENESS_LAGS} of "
    f"the residuals (each lag's autocorrelation against the one the fit's hat matrix gives white noise) has "
    f"p < {WHITENESS_P:g}; or, with --camera-noise, if the residual RMS (xy or theta) exceeds {RMS_LIMIT:g} x "
    "the given noise"
)
_COMPONENTS = ("x", "y", "theta")


@dataclass(frozen=True)
class Whiteness:
    """The Ljung-Box test of one pose component of one log: ``q`` the statistic, ``p`` its
    p-value under ``chi2(lags)``, ``rho`` (lags,) the residuals' autocorrelation, ``rho0``
    (lags,) a correct model's (from the hat matrix), ``n`` the residuals tested."""

    log: str
    component: str
    q: float
    p: float
    rho: np.ndarray
    rho0: np.ndarray
    n: int

    @property
    def passed(self) -> bool:
        """The component passes (white at the pre-registered level)."""
        return bool(self.p >= WHITENESS_P)


@dataclass(frozen=True)
class Quality:
    """The verdict ``"good"`` or ``"poor"``, one reason per failed check, the whiteness tests
    and, with a given camera noise, the residual RMS ratios (xy, theta) to it (else ``None``)."""

    verdict: str
    reasons: tuple[str, ...]
    tests: tuple[Whiteness, ...]
    rms_ratio: tuple[float, float] | None


def _global_rows(fit: FitResult, lay: Layout, jac: np.ndarray) -> tuple[np.ndarray, ...]:
    """Per window: the initial-state Jacobian ``J_w`` (K, R, 6), ``J_w B^-1`` (K, R, 6) and the
    global rows with the initial state eliminated, times ``S^-1`` and plain: ``G S^-1``, ``G``
    (K, R, Gf); ``R = W * 3`` residual rows."""
    nrm = fit.normal
    gfree = fit.free[: lay.n_global]
    pos = np.full(lay.n_global, -1)
    pos[gfree] = np.arange(int(gfree.sum()))
    S, Binv, Cf = nrm.schur(gfree)
    Sinv = np.linalg.pinv(S)
    K, R, _ = jac.shape
    Jw = jac[:, :, :6]
    G = np.zeros((K, R, int(gfree.sum())))
    for j in range(6, jac.shape[2]):
        col = pos[lay.local[:, j]]
        for k in np.flatnonzero(col >= 0):
            G[k, :, col[k]] += jac[k, :, j]
    JB = np.einsum("kri,kij->krj", Jw, Binv)
    G -= np.einsum("krj,kgj->krg", JB, Cf)
    return Jw, JB, G, G @ Sinv


def whiteness(fit: FitResult, lay: Layout, win: Windows, jac: np.ndarray, stems: list[str]) -> tuple[Whiteness, ...]:
    """The Ljung-Box test (module docstring) of each pose component of each log, from the
    fit's weighted residuals and the windows' Jacobians ``jac`` (K, W*3, 15)."""
    Jw, JB, G, GS = _global_rows(fit, lay, jac)
    W = win.length
    e = fit.residuals.reshape(win.count, W, 3)
    out = []
    for j, stem in enumerate(stems):
        ks = np.flatnonzero(win.log == j)
        ks = ks[np.lexsort((win.start[ks], win.segment[ks]))]
        rows = [(k, r) for k in ks for r in range(int(win.rows[k]))]
        kk = np.asarray([k for k, _ in rows])
        rr = np.asarray([r for _, r in rows])
        seg = win.segment[kk]
        for c, name in enumerate(_COMPONENTS):
            idx = rr * 3 + c
            ec = e[kk, rr, c]
            jw, jb = Jw[kk, idx], JB[kk, idx]
            g, gs = G[kk, idx], GS[kk, idx]
            n = ec.size
            h0 = np.sum(jb * jw, axis=1) + np.sum(gs * g, axis=1)
            denom_e, denom_h = float(ec @ ec), n - float(h0.sum())
            rho, rho0, npairs = [], [], []
            for lag in range(1, WHITENESS_LAGS + 1):
                a, b = slice(0, n - lag), slice(lag, n)
                same_seg = seg[a] == seg[b]
                same_win = same_seg & (kk[a] == kk[b])
                h = np.sum(gs[a] * g[b], axis=1) * same_seg + np.sum(jb[a] * jw[b], axis=1) * same_win
                rho.append(float(np.sum(ec[a] * ec[b] * same_seg)) / denom_e)
                rho0.append(-float(h.sum()) / denom_h)
                npairs.append(int(same_seg.sum()))
            rho_a, rho0_a = np.asarray(rho), np.asarray(rho0)
            q = float(n * (n + 2) * np.sum((rho_a - rho0_a) ** 2 / np.maximum(npairs, 1)))
            out.append(Whiteness(stem, name, q, float(chi2.sf(q, WHITENESS_LAGS)), rho_a, rho0_a, n))
    return tuple(out)


def judge(
    tests: tuple[Whiteness, ...], residual_rms: tuple[float, float], camera_noise: tuple[float, float] | None
) -> Quality:
    """The pre-registered verdict (:data:`QUALITY_RULE`) from the whiteness tests and, when the
    camera noise (sigma_xy [m], sigma_theta [rad]) is given, the residual RMS [m, rad]."""
    reasons = [
        f"{t.log}: {t.component} residuals are not white (Ljung-Box Q = {t.q:.1f} over lags 1-{WHITENESS_LAGS}, "
        f"p = {t.p:.2g} < {WHITENESS_P:g}): the model does not explain the log"
        for t in tests
        if not t.passed
    ]
    ratio = None
    if camera_noise is not None:
        ratio = (residual_rms[0] / camera_noise[0], residual_rms[1] / camera_noise[1])
        rows = zip(("xy", "theta"), ("m", "rad"), residual_rms, camera_noise, ratio, strict=True)
        for name, unit, rms, sig, q in rows:
            if not (q <= RMS_LIMIT):
                reasons.append(
                    f"the {name} residual RMS {rms:.3g} {unit} exceeds {RMS_LIMIT:g} x the given camera noise "
                    f"{sig:.3g} {unit} ({q:.2f} x)"
                )
    return Quality("poor" if reasons else "good", tuple(reasons), tests, ratio)
