"""Property 3 (Theorem 6, MODEL.md §6): D-feasible references are tracked with a bounded,
small ultimate error.

Scenario class (every hypothesis example is a batch of ``N`` such vehicles, 40 s each):

* reference: a circle built D-feasible by construction (closed-form margin >= 0.105,
  checked against :func:`~hovercraft_jax.core.feasibility.d_feasibility_margin` >= 0.1),
  or a small, slow Lissajous curve (ellipse or figure-eight) for which the package's
  margin over [0, 40] s is >= 0.1 (``assume``).  Both must also satisfy the
  *smallness condition* of Theorem 6 relative to the reference force:
  ``min_t u1r(t) >= U1R_MIN = 0.06 m/s^2``, so that the largest planar disturbance
  ``sqrt(2) * 0.02 = 0.028 m/s^2`` is below half the force the reference needs;
* start within 0.5 m of ``p_r(0)`` and 0.5 rad of ``theta_r(0)``, velocity between
  rest and the reference's;
* gains within ±20 % of the defaults; noise amplitudes and constant disturbance
  components each in [0, 0.02] resp. [-0.02, 0.02]; default vehicle (= controller model).

Asserted: the state stays finite, ``||e||`` never exceeds ``E_MAX`` = 1.5 m, and the
ultimate error ``max ||e||`` over t in [30, 40) s stays below the case's bound
:func:`ultimate_bound`.
"""

from __future__ import annotations

import math

import jax
import numpy as np
import pytest
from hypothesis import assume, given, note, settings
from hypothesis import strategies as st

from hovercraft_jax import RunSettings, VehicleParams, simulate_batch
from hovercraft_jax.core.feasibility import d_feasibility_margin, reference_inputs

from .strategies import d_feasible_circles, lissajous_candidates, near_cases
from .support import BATCH_HEALTH, FULL_AXES, Transformed, build_batch

#: a hypothesis suite: in the whole run (CI), not the edit loop (`-m "not slow"`)
pytestmark = pytest.mark.slow

N = 16
RUN = RunSettings(duration=40.0)
N_SAMPLES = 1000  # 40 s at Ts = 0.04 s
ULT_FROM = 750  # t = 30 s
E_MAX = 1.5
U1R_MIN = 0.06
VEH = VehicleParams()
FLOOR = 0.05


def ultimate_bound(case, u1r_min: float, u1r_max: float, Ts: float = 0.04) -> float:
    """Ultimate-error bound [m] of one case (the ``gamma_K(eps + delta + nu)`` of (39), made explicit).

    Derivation.  ``e`` is ``s = e' + lam e`` filtered by ``1/(d/dt + lam)``, so
    ultimately ``||e|| <= sup ||s|| / lam``.  Split ``s`` along the heading:

    * ``s1``: the force loop (19) keeps the *measured* ``s1`` within the hysteresis
      band ``eps``, overshooting it by at most one sample's drift
      ``|s1'| Ts <= (U1 + max u1r) Ts`` (16); the measured ``s`` differs from the true
      one by ``nu_v + lam nu_p``, at most ``sqrt(2) (nu_v + lam nu_p)`` in norm.  Term:
      ``(eps + (U1 + u1r_max) Ts + sqrt(2)(nu_v + lam nu_p)) / lam``.
    * ``s2``: in a steady state of (17), ``u1r sin(theta - theta_r) = -delta_2``; with
      ``theta = theta_d = theta_r - sat(k s2)`` (20) this gives
      ``k |s2| = asin(|delta_2| / u1r) <= asin(||delta_xy|| / min u1r)`` (the smallness
      condition keeps the argument <= 0.5).  Term: ``asin(||delta_xy|| / u1r_min) / (k lam)``.
      This is the dominant term on slow references: a constant disturbance has to be
      balanced by tilting a small reference force, which needs a large ``s2``.
    * ``FLOOR`` = 0.05 m for what the estimate leaves out (the orientation loop's own
      band and lag, and the tail of the transient).

    Measured (2 x 512 random + 2 x 512 extreme cases per reference kind, 3 seeds,
    start offsets, gains, noise and disturbance at the corners of their ranges):
    ultimate error up to 0.34 m random / 0.57 m extreme on circles and 0.28 / 0.52 m
    on Lissajous curves, median 0.06 m; the ratio measured / (bound without FLOOR) was at
    most 0.87.  In this test's own 25 examples x 16 runs per kind (ci profile): ultimate
    error median 0.045 / max 0.283 m on circles, median 0.063 / max 0.251 m on
    Lissajous curves, bounds 0.13-0.59 m, ratio measured / bound at most 0.59; largest
    ``||e||`` anywhere in a run 0.85 m (the 0.5 m start offset plus the transient),
    hence ``E_MAX`` = 1.5 m.  Noise-free, disturbance-free circles R = 2 m reach 0.01 m
    at v = 0.5 m/s and 0.07 m at v = 0.05 m/s.
    """
    g = case.gains
    U1 = max(VEH.F_fwd, VEH.F_rev) / VEH.m
    nu_p, nu_v = max(case.noise[0], case.noise[1]), max(case.noise[3], case.noise[4])
    d_xy = math.hypot(case.disturbance[0], case.disturbance[1])
    s1_term = (g.eps + (U1 + u1r_max) * Ts + math.sqrt(2) * (nu_v + g.lam * nu_p)) / g.lam
    s2_term = math.asin(min(1.0, d_xy / u1r_min)) / (g.k * g.lam)
    return FLOOR + s1_term + s2_term


@jax.jit
def _margins_and_u1r(refs):
    def one(r):
        _, u1r, _ = reference_inputs(r, VEH, horizon=40.0, n_points=2001)
        return d_feasibility_margin(r, VEH, horizon=40.0, n_points=2001), u1r.min(), u1r.max()

    return jax.vmap(one)(refs)


def _check_batch(cases):
    keys, X0, sc = build_batch(cases, RUN)
    margin, u1min, u1max = (np.asarray(a) for a in _margins_and_u1r(sc.reference))
    out = simulate_batch(keys, X0, sc, n_samples=N_SAMPLES, axes=FULL_AXES)
    X = np.asarray(out.X)
    e = np.linalg.norm(X[..., :2] - np.asarray(out.p_ref), axis=-1)
    ult = e[:, ULT_FROM:].max(axis=1)
    for i, c in enumerate(cases):
        b = ultimate_bound(c, float(u1min[i]), float(u1max[i]))
        finite = bool(np.isfinite(X[i]).all())
        ok = finite and e[i].max() < E_MAX and ult[i] < b
        if not ok:
            note(f"failing case (vehicle {i} of {len(cases)}): {c!r}")
            note(
                f"run: {RUN!r}, n_samples={N_SAMPLES}; rebuild: keys, X0, sc = build_batch([case], RUN); "
                f"out = simulate_batch(keys, X0, sc, n_samples={N_SAMPLES}, axes=FULL_AXES)"
            )
            note(
                f"d-margin {margin[i]:.4f}, u1r in [{u1min[i]:.4f}, {u1max[i]:.4f}], finite {finite}, "
                f"max |e| {e[i].max():.4f} (limit {E_MAX}), ultimate |e| {ult[i]:.4f} (bound {b:.4f})"
            )
        assert finite, "state diverged (non-finite)"
        assert e[i].max() < E_MAX, f"error {e[i].max():.3f} m exceeds {E_MAX} m"
        assert ult[i] < b, f"ultimate error {ult[i]:.4f} m above the bound {b:.4f} m"
    return margin, u1min


@st.composite
def circle_batches(draw):
    return [draw(near_cases(draw(d_feasible_circles(VEH, margin=0.1, min_speed=0.1)))) for _ in range(N)]


@settings(max_examples=25, suppress_health_check=BATCH_HEALTH)
@given(circle_batches())
def test_d_feasible_circles_stay_bounded_with_small_ultimate_error(cases):
    keys, X0, sc = build_batch(cases, RUN)
    margin, u1min, _ = (np.asarray(a) for a in _margins_and_u1r(sc.reference))
    # the constructive strategy must agree with the package's margin (precondition)
    assert np.all(margin >= 0.1), f"constructed circles not D-feasible by the package: {margin}"
    assert np.all(u1min >= U1R_MIN), u1min
    _check_batch(cases)


@st.composite
def lissajous_batches(draw):
    # the identity Transformed wrapper (exact: the same trajectory) only shares the
    # compiled simulator with the symmetry tests
    ref = Transformed(draw(lissajous_candidates()))
    margin, u1min, _ = (float(a[0]) for a in _margins_and_u1r(_stack1(ref)))
    note(f"reference {ref!r}: d-margin {margin:.4f}, min u1r {u1min:.4f}")
    assume(margin >= 0.1 and u1min >= U1R_MIN)
    return [draw(near_cases(ref)) for _ in range(N)]


def _stack1(ref):
    return jax.tree.map(lambda a: np.asarray([a], np.float64), ref)


@settings(max_examples=25, suppress_health_check=BATCH_HEALTH)
@given(lissajous_batches())
def test_d_feasible_lissajous_stay_bounded_with_small_ultimate_error(cases):
    _check_batch(cases)
