"""An independent re-checker of the exported invariance certificate (``hovercraft-certificate/1``).

``python -m tests.analyses.certify_recheck DIR [--cells N] [--seed S]`` reads ``DIR/certificate.json``
and ``DIR/certificate.npz`` (the export of ``hovercraft_jax.analyses.certify.export``) and re-checks
every cell of the set, or ``N`` of them drawn at random with seed ``S``, in ``mpmath.iv`` interval
arithmetic at :data:`PREC` bits.  It shares no code with the search (nothing of
``hovercraft_jax.analyses.certify`` is imported here): every formula below is derived and written
anew, from the plant (1)-(6) and the law (11)-(30) as the project's core implements them, and only
the export's numbers are read.  Exit status 0: no disagreement; 1: a disagreement (a cell the search
accepted that the re-checker cannot confirm, or an export inconsistent with itself); 2: an export
that cannot be read.

The reduced system (SI units; lambda = beta).  With ``S = v + beta (p - c)`` (``c`` the circle's
centre) the plant gives ``S' = u1 (cos theta, sin theta) + delta`` exactly, and ``s = e' + beta e =
S - (p_r' + beta (p_r - c))``.  On the circle ``p_r = c + R (cos phi, sin phi)``, ``phi' = w = v / R``,
the reference force ``f_r = p_r'' + beta p_r' = R w sqrt(w^2 + beta^2) (cos theta_r, sin theta_r)``
turns at ``w``, and ``p_r' + beta (p_r - c)`` lies a quarter turn behind it, so in the frame of
``theta_r`` (``R(-a)`` the rotation by ``-a``)

    sigma = R(-theta_r) s = R(-theta_r) S - g,   g = (0, -R sqrt(w^2 + beta^2)) [m/s],
    sigma' = u1 (cos psi, sin psi) - u1r (1, 0) + w (sigma_y, -sigma_x) + d,   u1r = R w sqrt(w^2 + beta^2)
    psi' = omega - w,   omega' = -gamma omega + u2 + delta_theta,   psi = theta - theta_r.

``d = R(-theta_r) delta_xy`` lies in the disk of radius ``rho`` [m/s^2] (``sqrt(lx^2 + ly^2)`` for the
box bound, ``lx`` for the disk bound) and ``|delta_theta| <= lt`` [rad/s^2].

Both one-period maps of a leaf box, for each command the law may give from it, must land inside the
set's cells and inside the grid:

* the exact flow at ``t = Ts`` for every measurable disturbance (variation of constants):
  ``omega(t) = omega_0 E + u2 e + D_w``, ``psi(t) = psi_0 - w t + omega_0 e + u2 q + D_p`` with
  ``E = exp(-gamma t)``, ``e = (1 - E) / gamma``, ``q = (t - e) / gamma``, ``|D_w| <= lt e``,
  ``|D_p| <= lt q``; ``sigma(t) = R(-w t) sigma_0 + u1 I - u1r (sin(w t) / w, -2 sin^2(w t / 2) / w) +
  D_s`` with ``|D_s,i| <= rho t`` and ``I = int_0^t (cos chi, sin chi) dr``, ``chi(r) = psi_0 - w t +
  int_0^r omega``, enclosed to first order about ``chi(0)`` with the remainder ``(t^2 / 2) (-sin X,
  cos X) Omega`` (``Omega`` the range of omega over ``[0, t]``, ``X = chi(0) + [0, t] Omega``);
* the project's RK4 map (``substeps`` steps of ``h = Ts / substeps``, exact real ``h``) in the frame
  of ``theta_r`` at the sample, every stage disturbance anywhere in its box: RK4 commutes with the
  linear map to ``S``, whose slopes are ``u1 (cos, sin)(theta_stage) + delta_stage``; the yaw pair is
  linear, so each stage heading is written once as an exact linear form in ``(theta_0, omega_0, u2,
  the stage disturbances)`` (no dependency growth), and the planar part sums the stage slopes.
  Afterwards ``sigma = R(-w Ts) S - g`` and ``psi = theta - w Ts``.

The law's command set: the measured ``sigma-hat = sigma + n`` (``n`` in the disk of radius
``sqrt(a_x^2 + a_y^2)``, ``a_i = nu_v,i + beta nu_p,i``), ``psi-hat = psi + nu_theta``, ``omega-hat =
omega + nu_omega``; ``s1 = cos psi sigma_x + sin psi sigma_y``, ``s2 = cos psi sigma_y - sin psi
sigma_x``, ``theta_err = wrap(psi + sat(k s2))``, ``s2' = u1r sin psi - omega s1``, ``theta_d' = w -
k s2' 1{|k s2| < theta_max}``, ``s_theta = omega - theta_d' + lam_theta theta_err``; ``sign u1 =
-sgn_eps(s1)``, ``sign u2 = -sgn_eps_theta(s_theta)`` with any held sign inside the band, each signal
widened by the export's ``signal_slack``; the inputs of Table 2 (one fan at a time): ``(+,+)``:
``(u1_fwd, u2_fwd)``, ``(+,-)``: ``(u1_fwd, -u2_fwd)``, ``(-,+)``: ``(-u1_rev, u2_rev)``, ``(-,-)``:
``(-u1_rev, -u2_rev)``.

Charts: ``state`` is ``z = (sigma_x, sigma_y, psi, omega)``; ``law`` is ``y = (s1, s2, psi + sat(k
s2), omega)`` of the true state, with ``psi = y_2 - sat(k y_1)`` and ``sigma = R(psi) (s1, s2)``.

Containment: an image box ``[a, b]`` per axis overlaps the cells ``i`` with ``edge_i <= b`` and
``edge_{i+1} >= a``, where ``edge_i = lo + i * step`` (float64, converted exactly); every such cell must
be in the set, and ``a > edge_0``, ``b < edge_n`` (else it touches a cell outside the grid).
"""

from __future__ import annotations

import argparse
import bisect
import contextlib
import itertools
import json
import sys
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from mpmath import iv

__all__ = [
    "PREC",
    "CellCheck",
    "CellGrid",
    "check_cell",
    "precision",
    "RecheckResult",
    "System",
    "load_export",
    "recheck",
    "verdict_of",
    "main",
]

#: mpmath's working precision [bits] (float64's 53 are converted exactly; 113 keeps its own rounding tiny)
PREC = 113
FORMAT = "hovercraft-certificate/1"
LEAF_RULE = "bisect at level j = 0 .. d - 1 along axis j % 4 at lo + 0.5 * (hi - lo) (float64)"
#: the sign pairs ``(sign u1, sign u2)`` of Table 2, by command index
COMMAND_SIGNS = ((1, 1), (1, -1), (-1, 1), (-1, -1))
#: the most unconfirmed cells listed by :meth:`RecheckResult.lines`
LISTED = 10


@contextlib.contextmanager
def precision() -> Iterator[None]:
    """``mpmath.iv`` at :data:`PREC` bits within the block (its former precision restored after)."""
    old = iv.prec
    iv.prec = PREC
    try:
        yield
    finally:
        iv.prec = old


def _p(x: float) -> Any:
    """The exact interval ``[x, x]`` of a float."""
    return iv.mpf(float(x))


def _box(lo: float, hi: float) -> Any:
    """The exact interval ``[lo, hi]`` of two floats."""
    return iv.mpf([float(lo), float(hi)])


def _hull(a: Any, b: Any) -> Any:
    """``[a, b]`` of two degenerate intervals (points) ``a <= b``."""
    return iv.mpf([a, b])


def _sym(r: Any) -> Any:
    """``[-r, r]`` for an interval ``r >= 0`` (its upper end)."""
    return _hull(-r.b, r.b)


def _sat(x: Any, a: Any) -> Any:
    """``clip(x, -a, a)`` of an interval (``a`` a point): monotone, so its ends' images."""

    def one(p: Any) -> Any:
        return a if p > a else (-a if p < -a else p)

    return _hull(one(x.a), one(x.b))


def _rot(c: Any, s: Any, x: Any, y: Any) -> tuple[Any, Any]:
    """``R(-a) (x, y) = (c x + s y, c y - s x)`` for ``c = cos a``, ``s = sin a``."""
    return c * x + s * y, c * y - s * x


@dataclass(frozen=True)
class _Form:
    """An exact linear form ``c_th theta_0 + c_om omega_0 + c_u u2 + dist`` (``dist`` the enclosure of
    its stage-disturbance part over every disturbance in the box)."""

    c_th: Any
    c_om: Any
    c_u: Any
    dist: Any

    def __call__(self, th: Any, om: Any, u2: Any) -> Any:
        """The form's enclosure for ``theta_0`` [rad], ``omega_0`` [rad/s] and ``u2`` [rad/s^2]."""
        return self.c_th * th + self.c_om * om + self.c_u * u2 + self.dist


class System:
    """The reduced loop of an export's ``cell``, ``chart`` and ``signal_slack`` as exact-float
    intervals, with the constants the maps share (enclosures computed once at :data:`PREC` bits).

    Units: time [s], sigma [m/s], psi [rad], omega [rad/s], u1 and the planar disturbance [m/s^2],
    u2 and delta_theta [rad/s^2]."""

    def __init__(self, doc: dict[str, Any]) -> None:
        cell, chart = doc["cell"], doc["chart"]
        self.chart = str(chart["name"])
        self.chart_k, self.chart_tmax = _p(chart["k"]), _p(chart["theta_max"])
        self.T = _p(cell["Ts"])
        self.n_sub = int(cell["substeps"])
        self.beta, self.gamma = _p(cell["beta"]), _p(cell["gamma"])
        self.k, self.lam_th = _p(cell["k"]), _p(cell["lam_theta"])
        self.theta_max = _p(cell["theta_max"])
        slack = _p(doc["signal_slack"])
        if slack.a < 0:
            raise ValueError("certify_recheck: signal_slack < 0")
        # the band edges widened by the slack, read conservatively: "may be" where undecided
        self.band1 = _p(cell["eps"]) + slack
        self.band2 = _p(cell["eps_theta"]) + slack
        R, v = _p(cell["radius"]), _p(cell["speed"])
        self.w = v / R
        norm = iv.sqrt(self.w**2 + self.beta**2)
        self.u1r = R * self.w * norm
        self.gy = -(R * norm)  # g = (0, gy)
        self.inputs = []
        for su1, su2 in COMMAND_SIGNS:
            u1 = _p(cell["u1_fwd"]) if su1 > 0 else -_p(cell["u1_rev"])
            u2 = (_p(cell["u2_fwd"]) if su1 > 0 else _p(cell["u2_rev"])) * su2
            self.inputs.append((u1, u2))
        noise = [_p(x) for x in cell["noise"]]
        ax, ay = noise[3] + self.beta * noise[0], noise[4] + self.beta * noise[1]
        self.noise = (_sym(iv.sqrt(ax**2 + ay**2)), _sym(noise[2]), _sym(noise[5]))
        lx, ly, lt = (_p(x) for x in cell["disturbance"])
        bound = cell.get("bound", "box")
        if bound not in ("box", "disk"):
            raise ValueError(f"certify_recheck: bound = {bound!r}: allowed is 'box' or 'disk'")
        self.rho = lx if bound == "disk" else iv.sqrt(lx**2 + ly**2)
        self.lt = lt
        self._flow_constants()
        self._rk4_constants()

    # ------------------------------------------------------------------ the exact flow at Ts
    def _flow_constants(self) -> None:
        T, g = self.T, self.gamma
        self.E = iv.exp(-(g * T))
        self.e = (1 - self.E) / g
        self.q = (T - self.e) / g
        self.D_om = _sym(self.lt * self.e)
        self.D_psi = _sym(self.lt * self.q)
        self.D_sig = _sym(self.rho * T)
        self.om_E_range = _hull(self.E.a, iv.mpf(1))  # exp(-gamma r), r in [0, Ts]
        self.om_e_range = _hull(iv.mpf(0), self.e.b)  # e(r), r in [0, Ts]
        self.t_range = _hull(iv.mpf(0), T.b)
        self.half_t2 = T**2 / 2
        wt = self.w * T
        self.turn = wt
        self.c_turn, self.s_turn = iv.cos(wt), iv.sin(wt)
        self.ref_x = self.u1r * iv.sin(wt) / self.w
        self.ref_y = -(self.u1r * 2 * iv.sin(wt / 2) ** 2 / self.w)

    def exact_flow(self, z: tuple[Any, ...], command: int) -> tuple[Any, ...]:
        """An enclosure of the exact state at ``t = Ts`` from every state of the box ``z`` under the
        held ``command`` and every measurable disturbance in its bounds (module docstring)."""
        sx, sy, psi, om = z
        u1, u2 = self.inputs[command]
        om1 = om * self.E + u2 * self.e + self.D_om
        psi1 = psi - self.turn + om * self.e + u2 * self.q + self.D_psi
        Om = om * self.om_E_range + u2 * self.om_e_range + _sym(self.lt * self.e)
        chi0 = psi - self.turn
        X = chi0 + self.t_range * Om
        Ic = self.T * iv.cos(chi0) - self.half_t2 * (iv.sin(X) * Om)
        Is = self.T * iv.sin(chi0) + self.half_t2 * (iv.cos(X) * Om)
        rx, ry = _rot(self.c_turn, self.s_turn, sx, sy)
        return rx + u1 * Ic - self.ref_x + self.D_sig, ry + u1 * Is - self.ref_y + self.D_sig, psi1, om1

    # ------------------------------------------------------------------ the RK4 map
    def _rk4_constants(self) -> None:
        """The linear forms of every RK4 stage heading and of the final (theta, omega), and the
        weights ``(h / 6) (1, 2, 2, 1)`` of the stage slopes (exact real ``h = Ts / substeps``)."""
        n = self.n_sub
        m = 4 * n
        h = self.T / n
        zero, one = iv.mpf(0), iv.mpf(1)

        def var(i: int) -> list:
            v = [zero] * (3 + m)
            v[i] = one
            return v

        def lin(*terms: tuple[Any, list]) -> list:
            return [sum((c * t[i] for c, t in terms), zero) for i in range(3 + m)]

        th, om, u = var(0), var(1), var(2)
        stages, weights = [], []
        for i in range(n):
            th_s, om_s = th, om
            k_th, k_om = [], []
            for q in range(4):
                stages.append(th_s)
                weights.append(h / 6 * (1 if q in (0, 3) else 2))
                k_th.append(om_s)
                k_om.append(lin((-self.gamma, om_s), (one, u), (one, var(3 + 4 * i + q))))
                if q < 3:
                    a = h / 2 if q < 2 else h
                    th_s, om_s = lin((one, th), (a, k_th[-1])), lin((one, om), (a, k_om[-1]))
            th = lin((one, th), *((h / 6 * c, k) for c, k in zip((1, 2, 2, 1), k_th, strict=True)))
            om = lin((one, om), *((h / 6 * c, k) for c, k in zip((1, 2, 2, 1), k_om, strict=True)))
        D = _sym(self.lt)

        def form(v: list) -> _Form:
            return _Form(v[0], v[1], v[2], sum((c * D for c in v[3:]), iv.mpf(0)))

        self.stage_forms = [form(v) for v in stages]
        self.th_form, self.om_form = form(th), form(om)
        self.weights = weights
        self.D_S = sum((wq * _sym(self.rho) for wq in weights), iv.mpf(0))

    def rk4_map(self, z: tuple[Any, ...], command: int) -> tuple[Any, ...]:
        """An enclosure of the RK4 map's image of the box ``z`` under ``command`` for every stage
        disturbance in its box (module docstring)."""
        sx, sy, psi, om = z
        u1, u2 = self.inputs[command]
        cx = sy_ = iv.mpf(0)
        for f, wq in zip(self.stage_forms, self.weights, strict=True):
            th = f(psi, om, u2)
            cx += wq * iv.cos(th)
            sy_ += wq * iv.sin(th)
        Sx = sx + u1 * cx + self.D_S
        Sy = sy + self.gy + u1 * sy_ + self.D_S
        th1, om1 = self.th_form(psi, om, u2), self.om_form(psi, om, u2)
        rx, ry = _rot(self.c_turn, self.s_turn, Sx, Sy)
        return rx, ry - self.gy, th1 - self.turn, om1

    # ------------------------------------------------------------------ the law
    def law_signals(self, z: tuple[Any, ...]) -> tuple[Any, Any]:
        """Enclosures of ``(s1, s_theta)`` [m/s, rad/s] over the measured states of the box ``z``."""
        n_sig, n_psi, n_om = self.noise
        sx, sy, psi, om = z[0] + n_sig, z[1] + n_sig, z[2] + n_psi, z[3] + n_om
        c, s = iv.cos(psi), iv.sin(psi)
        s1, s2 = c * sx + s * sy, c * sy - s * sx
        ks2 = self.k * s2
        th_err = _wrap(psi + _sat(ks2, self.theta_max))
        ds2 = self.u1r * s - om * s1
        a = self.theta_max
        if ks2.a > -a and ks2.b < a:
            unsat = iv.mpf(1)
        elif ks2.b <= -a or ks2.a >= a:
            unsat = iv.mpf(0)
        else:
            unsat = iv.mpf([0, 1])
        dth_d = self.w - self.k * ds2 * unsat
        return s1, om - dth_d + self.lam_th * th_err

    def commands(self, z: tuple[Any, ...]) -> list[int]:
        """The command indices the law may give from some state of the box ``z``, some admissible
        noise and some held sign (``sgn_eps(s) = +1`` may be where ``s >= -eps``, ``-1`` where
        ``s <= eps``; ``sign u = -sgn_eps``)."""
        s1, st = self.law_signals(z)
        may = {}
        for name, sig, band in (("1", s1, self.band1), ("2", st, self.band2)):
            may[name, -1] = sig.b >= -band.b  # sgn_eps = +1: sign u = -1
            may[name, 1] = sig.a <= band.b  # sgn_eps = -1: sign u = +1
        return [c for c, (su1, su2) in enumerate(COMMAND_SIGNS) if may["1", su1] and may["2", su2]]

    # ------------------------------------------------------------------ the chart
    def to_state(self, y: tuple[Any, ...]) -> tuple[Any, ...]:
        """Chart coordinates -> ``z`` (an enclosure)."""
        if self.chart == "state":
            return tuple(y)
        s1, s2, te, om = y
        psi = te - _sat(self.chart_k * s2, self.chart_tmax)
        c, s = iv.cos(psi), iv.sin(psi)
        return c * s1 - s * s2, s * s1 + c * s2, psi, om

    def to_chart(self, z: tuple[Any, ...]) -> tuple[Any, ...]:
        """``z`` -> chart coordinates (an enclosure)."""
        if self.chart == "state":
            return tuple(z)
        sx, sy, psi, om = z
        c, s = iv.cos(psi), iv.sin(psi)
        s2 = c * sy - s * sx
        return c * sx + s * sy, s2, psi + _sat(self.chart_k * s2, self.chart_tmax), om


def _wrap(x: Any) -> Any:
    """``wrap`` into ``(-pi, pi]`` of an interval: the identity inside ``(-pi, pi)``, else ``[-pi, pi]``."""
    pi = iv.pi
    if x.a > -pi.a and x.b < pi.a:
        return x
    return _hull(-pi.b, pi.b)


class CellGrid:
    """The export's grid and set: the cell edges ``lo + i * step`` (float64, then exact)."""

    def __init__(self, doc: dict[str, Any], cells: np.ndarray) -> None:
        g = doc["grid"]
        self.lo = [float(x) for x in g["lo"]]
        self.step = [float(x) for x in g["step"]]
        self.shape = [int(x) for x in g["shape"]]
        self.float_edges = [
            [lo + float(i) * st for i in range(n + 1)] for lo, st, n in zip(self.lo, self.step, self.shape, strict=True)
        ]
        self.edges = [[_p(e) for e in axis] for axis in self.float_edges]
        self.cells = {tuple(int(v) for v in c) for c in cells}

    def needed(self, image: tuple[Any, ...]) -> tuple[list[tuple[int, ...]] | None, str]:
        """The cells the box ``image`` overlaps, or None (and why) where it touches a cell outside the
        grid."""
        ranges = []
        for a, x in enumerate(image):
            E = self.edges[a]
            if not (x.a > E[0] and x.b < E[-1]):
                return None, f"leaves the grid along axis {a}"
            first = bisect.bisect_left(E, x.a) - 1  # E[i + 1] >= a
            last = bisect.bisect_right(E, x.b) - 1  # E[i] <= b
            ranges.append(range(first, last + 1))
        return list(itertools.product(*ranges)), ""

    def leaves(self, cell: tuple[int, ...], depth: int) -> list[list[tuple[float, float]]]:
        """The ``2 ** depth`` leaves of a cell by the export's rule (float64 midpoints)."""
        boxes = [[(self.float_edges[a][i], self.float_edges[a][i + 1]) for a, i in enumerate(cell)]]
        for j in range(depth):
            axis = j % 4
            nxt = []
            for b in boxes:
                lo, hi = b[axis]
                mid = lo + 0.5 * (hi - lo)
                nxt += [[*b[:axis], (lo, mid), *b[axis + 1 :]], [*b[:axis], (mid, hi), *b[axis + 1 :]]]
            boxes = nxt
        return boxes


@dataclass(frozen=True)
class CellCheck:
    """One re-checked cell: its grid index, the depth the export gives (-1: the search failed it),
    the leaves re-checked (``2 ** depth``, or 1 at depth 0 for a failed cell; fewer where one failed
    first), whether every leaf maps into the set, the first failing leaf's reason (command, map,
    what it leaves) and, where it holds, the set cells its images overlap."""

    cell: tuple[int, ...]
    depth: int
    leaves: int
    holds: bool
    culprit: str
    needed: frozenset[tuple[int, ...]]


@dataclass(frozen=True)
class RecheckResult:
    """The re-check of one export: what it claims (``certified``, ``reason``, ``U`` [m] or None), the
    set's size, the re-checked cells, whether they are the whole set, the leaves re-checked and the
    time [s]; ``u_floor`` [m]: ``max ||s|| / lambda`` over the set's cells at the samples (enclosed, its
    lower end), which ``U`` must not be below."""

    certified: bool
    reason: str
    U: float | None
    total_cells: int
    checks: tuple[CellCheck, ...]
    complete: bool
    leaves: int
    wall_s: float
    u_floor: float
    u_ok: bool
    failed_in_export: int

    @property
    def accepted(self) -> tuple[CellCheck, ...]:
        """The re-checked cells the search accepted (depth >= 0)."""
        return tuple(c for c in self.checks if c.depth >= 0)

    @property
    def confirmed(self) -> int:
        """Search-accepted cells whose every leaf the re-checker maps into the set."""
        return sum(c.holds for c in self.accepted)

    @property
    def unconfirmed(self) -> tuple[CellCheck, ...]:
        """Search-accepted cells the re-checker cannot confirm: disagreements."""
        return tuple(c for c in self.accepted if not c.holds)

    @property
    def failed(self) -> tuple[CellCheck, ...]:
        """The re-checked cells the search failed (depth -1)."""
        return tuple(c for c in self.checks if c.depth < 0)

    @property
    def also_failed(self) -> int:
        """Search-failed cells the re-checker fails too (at depth 0)."""
        return sum(not c.holds for c in self.failed)

    @property
    def recheck_accepts(self) -> int:
        """Cells the search failed that the re-checker accepts at depth 0 (it may be tighter)."""
        return sum(c.holds for c in self.failed)

    @property
    def leaves_per_s(self) -> float:
        """Leaves re-checked per second of wall time [1/s]."""
        return self.leaves / self.wall_s if self.wall_s > 0 else float("inf")

    @property
    def disagreement(self) -> bool:
        """An unconfirmed accepted cell, a ``U`` below the set's own bound, or a certified export with
        failing cells."""
        return bool(self.unconfirmed) or not self.u_ok or (self.certified and self.failed_in_export > 0)

    @property
    def verdict(self) -> tuple[str, str]:
        """``("certificate confirmed", "")`` or ``("not a certificate", reason)``."""
        return verdict_of(
            certified=self.certified,
            export_reason=self.reason,
            complete=self.complete,
            checked=len(self.checks),
            total=self.total_cells,
            unconfirmed=len(self.unconfirmed),
            failed_in_export=self.failed_in_export,
            u_ok=self.u_ok,
        )

    def lines(self) -> list[str]:
        """The report: a few lines of text."""
        what = "all" if self.complete else "a sample of"
        out = [
            f"re-checked {what} {len(self.checks)} of {self.total_cells} cells: {self.leaves} leaves in "
            f"{self.wall_s:.2f} s ({self.leaves_per_s:.1f} leaves/s, mpmath.iv at {PREC} bits)",
            f"search-accepted: {len(self.accepted)} re-checked, {self.confirmed} confirmed, "
            f"{len(self.unconfirmed)} unconfirmed",
            f"search-failed: {len(self.failed)} re-checked at depth 0, {self.also_failed} also failed, "
            f"{self.recheck_accepts} accepted by the re-checker",
        ]
        for c in self.unconfirmed[:LISTED]:
            out.append(f"  unconfirmed cell {list(c.cell)} (depth {c.depth}): {c.culprit}")
        if len(self.unconfirmed) > LISTED:
            out.append(f"  ... and {len(self.unconfirmed) - LISTED} more")
        u = "none" if self.U is None else f"{self.U:.6g} m"
        out.append(
            f"U: {u}; the set's own max ||s|| / lambda at the samples is {self.u_floor:.6g} m"
            + ("" if self.u_ok else " (U is below it)")
        )
        v, why = self.verdict
        out.append(f"verdict: {v}" + (f" ({why})" if why else ""))
        return out


def verdict_of(
    *,
    certified: bool,
    export_reason: str,
    complete: bool,
    checked: int,
    total: int,
    unconfirmed: int,
    failed_in_export: int,
    u_ok: bool,
) -> tuple[str, str]:
    """``("certificate confirmed", "")`` only where the export says certified, every cell was
    re-checked and confirmed, none fails and ``U`` passes its check; else ``("not a certificate",
    reasons)``."""
    why = []
    if unconfirmed:
        why.append(f"the re-checker cannot confirm {unconfirmed} search-accepted cell(s)")
    if not certified:
        why.append(f"the export says not certified: {export_reason}")
    elif failed_in_export:
        why.append(f"the export says certified but {failed_in_export} cell(s) have depth -1")
    if not u_ok:
        why.append("U is below the set's own max ||s|| / lambda")
    if not complete:
        why.append(f"only a sample was re-checked ({checked} of {total} cells)")
    return ("not a certificate", "; ".join(why)) if why else ("certificate confirmed", "")


def load_export(path: str | Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The document and arrays of an export: a folder holding ``certificate.json`` and
    ``certificate.npz``, or the path of the ``.json`` (the ``.npz`` beside it)."""
    p = Path(path)
    js = p / "certificate.json" if p.is_dir() else p
    doc = json.loads(js.read_text())
    with np.load(js.with_suffix(".npz"), allow_pickle=False) as z:
        arrays = {"cells": np.asarray(z["cells"]), "depth": np.asarray(z["depth"])}
    return doc, arrays


def _validate(doc: dict[str, Any], cells: np.ndarray, depth: np.ndarray) -> None:
    """``ValueError`` unless the export is one this re-checker reads (format, leaf rule, chart, grid,
    cells inside the grid and distinct, depths >= -1)."""
    if doc.get("format") != FORMAT:
        raise ValueError(f"certify_recheck: format {doc.get('format')!r}: allowed is {FORMAT!r}")
    if doc.get("leaves") != LEAF_RULE:
        raise ValueError(f"certify_recheck: leaf rule {doc.get('leaves')!r} is not the one this re-checker knows")
    if doc["chart"]["name"] not in ("state", "law"):
        raise ValueError(f"certify_recheck: chart {doc['chart']['name']!r}: allowed is 'state' or 'law'")
    g = doc["grid"]
    if not (len(g["lo"]) == len(g["step"]) == len(g["shape"]) == 4) or min(g["step"]) <= 0:
        raise ValueError("certify_recheck: the grid needs 4 axes with steps > 0")
    if cells.ndim != 2 or cells.shape[1] != 4 or depth.shape != (cells.shape[0],):
        raise ValueError(f"certify_recheck: cells {cells.shape} and depth {depth.shape}: allowed is (m, 4) and (m,)")
    if len(cells) and (np.any(cells < 0) or np.any(cells >= np.asarray(g["shape"]))):
        raise ValueError("certify_recheck: a cell index lies outside the grid")
    if len({tuple(c) for c in cells.tolist()}) != len(cells):
        raise ValueError("certify_recheck: repeated cells")
    if np.any(depth < -1):
        raise ValueError("certify_recheck: a depth below -1")


def check_cell(sys_: System, grid: CellGrid, cell: tuple[int, ...], depth: int) -> CellCheck:
    """Re-check one cell at the export's ``depth`` (a failed cell, depth -1, at depth 0)."""
    d = max(depth, 0)
    needed: set[tuple[int, ...]] = set()
    leaves = 0
    for leaf in grid.leaves(cell, d):
        leaves += 1
        z = sys_.to_state(tuple(_box(lo, hi) for lo, hi in leaf))
        for c in sys_.commands(z):
            for name, f in (("exact", sys_.exact_flow), ("rk4", sys_.rk4_map)):
                image = sys_.to_chart(f(z, c))
                cells, why = grid.needed(image)
                if cells is None:
                    return CellCheck(cell, depth, leaves, False, f"command {c}, {name} map: {why}", frozenset())
                missing = [x for x in cells if x not in grid.cells]
                if missing:
                    why = f"command {c}, {name} map: needs cell {list(missing[0])} (not in the set)"
                    return CellCheck(cell, depth, leaves, False, why, frozenset())
                needed.update(cells)
    return CellCheck(cell, depth, leaves, True, "", frozenset(needed))


def _u_floor(sys_: System, grid: CellGrid, cells: np.ndarray) -> Any:
    """An enclosure of ``max ||s|| / beta`` [m] over the set's cells at the samples: per cell the
    largest ``|coordinate|`` of its first two (``sigma``, or ``(s1, s2)`` in the law chart: the same
    norm) at the corner farthest from 0."""
    if len(cells) == 0:
        return iv.mpf(0)
    far = []
    for a in range(2):
        e = np.asarray(grid.float_edges[a])
        far.append(np.maximum(np.abs(e[cells[:, a]]), np.abs(e[cells[:, a] + 1])))
    i = int(np.argmax(np.hypot(far[0], far[1])))
    return iv.sqrt(_p(far[0][i]) ** 2 + _p(far[1][i]) ** 2) / sys_.beta


def recheck(
    path_or_docs: str | Path | tuple[dict[str, Any], dict[str, np.ndarray]],
    cells: int | Sequence[int] | None = None,
    seed: int = 0,
) -> RecheckResult:
    """Re-check an export: a folder (:func:`load_export`) or a ``(document, arrays)`` pair.

    ``cells``: None re-checks every cell; an int ``N`` that many rows drawn at random (seed ``seed``);
    a sequence of ints those rows of the arrays."""
    doc, arrays = load_export(path_or_docs) if isinstance(path_or_docs, (str, Path)) else path_or_docs
    set_cells = np.asarray(arrays["cells"], np.int64).reshape(-1, 4)
    depth = np.asarray(arrays["depth"], np.int64)
    _validate(doc, set_cells, depth)
    m = len(set_cells)
    if cells is None:
        rows = np.arange(m)
    elif isinstance(cells, (int, np.integer)):
        rows = np.sort(np.random.default_rng(seed).choice(m, size=min(int(cells), m), replace=False))
    else:
        rows = np.unique(np.asarray(cells, np.int64))
        if len(rows) and (rows.min() < 0 or rows.max() >= m):
            raise ValueError(f"certify_recheck: rows {rows.tolist()} outside 0 .. {m - 1}")
    with precision():
        t0 = time.perf_counter()
        sys_ = System(doc)
        grid = CellGrid(doc, set_cells)
        checks = tuple(check_cell(sys_, grid, tuple(int(v) for v in set_cells[r]), int(depth[r])) for r in rows)
        wall = time.perf_counter() - t0
        floor = _u_floor(sys_, grid, set_cells)
        U = doc.get("U")
        u_ok = U is None or bool(_p(U) >= floor.a)
        u_floor = float(floor.a)
    return RecheckResult(
        certified=bool(doc["certified"]),
        reason=str(doc.get("reason", "")),
        U=None if U is None else float(U),
        total_cells=m,
        checks=checks,
        complete=len(rows) == m,
        leaves=sum(c.leaves for c in checks),
        wall_s=wall,
        u_floor=u_floor,
        u_ok=u_ok,
        failed_in_export=int(np.sum(depth < 0)),
    )


def main(argv: Sequence[str] | None = None) -> int:
    """The command line (module docstring); returns the exit status."""
    ap = argparse.ArgumentParser(prog="python -m tests.analyses.certify_recheck", description=__doc__.split("\n")[0])
    ap.add_argument("dir", help="the run folder holding certificate.json and certificate.npz")
    ap.add_argument("--cells", type=int, default=None, help="re-check this many cells drawn at random (default: all)")
    ap.add_argument("--seed", type=int, default=0, help="the seed of the drawn cells")
    args = ap.parse_args(argv)
    try:
        result = recheck(args.dir, cells=args.cells, seed=args.seed)
    except (OSError, ValueError, KeyError) as err:
        print(f"certify_recheck: cannot re-check {args.dir}: {err}", file=sys.stderr)
        return 2
    for line in result.lines():
        print(line)
    return 1 if result.disagreement else 0


if __name__ == "__main__":
    sys.exit(main())
