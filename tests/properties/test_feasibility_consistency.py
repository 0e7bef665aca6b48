"""Property 5: the feasibility margins agree with the reference inputs they summarise.

For random references (circles of any radius and speed, Lissajous curves), random
vehicles (forward and reverse thrust independent) and either reference family, on the
margins' own time grid (:func:`~hovercraft_jax.core.feasibility.reference_inputs`):

* a negative D-feasibility margin has some grid time with ``(u1r, u2r)`` outside the
  D-feasible box (10) ``-F_rev/m < u1r < F_fwd/m, |u2r| < min(F) l/J``; a positive one
  has every grid time strictly inside;
* a negative feasibility margin has some grid time with a needed fan force outside
  ``[-F_rev, F_fwd]`` (inverting ``u1 = (Fs+Fp)/m, u2 = (Fs-Fp) l/J``), a positive one none;
* D-feasible implies feasible, quantitatively: ``feasibility_margin >= d_margin`` whenever
  ``d_margin >= 0``.  Derivation: with slack ``d``, ``m u1r <= (1-d) F_fwd`` and
  ``J |u2r| / l <= (1-d) min F``, so ``Fs = (m u1r + J u2r / l)/2 <= (1-d)(F_fwd + min F)/2
  <= (1-d) F_fwd``; likewise ``Fs >= -(1-d) F_rev`` and the same for ``Fp``: every fan keeps
  a relative slack ``>= d``;
* both margins equal the minimum of the pointwise slacks recomputed here (1e-12).
"""

from __future__ import annotations

import math

import hypothesis.strategies as st
import jax
import numpy as np
import pytest
from hypothesis import given, note, settings

from hovercraft_jax import Circle, VehicleParams
from hovercraft_jax.core.feasibility import d_feasibility_margin, feasibility_margin, reference_inputs

from .strategies import lissajous_candidates, unit, vehicles
from .support import BATCH_HEALTH, stack_trees

#: a hypothesis suite: in the whole run (CI), not the edit loop (`-m "not slow"`)
pytestmark = pytest.mark.slow

M = 24  # references per example
HORIZON = 60.0
N_POINTS = 601
TOL = 1e-12


@jax.jit
def _margins(refs, vehs, family):
    def one(r, v, fam):
        t, u1r, u2r = reference_inputs(r, v, horizon=HORIZON, n_points=N_POINTS, family=fam)
        dm = d_feasibility_margin(r, v, horizon=HORIZON, n_points=N_POINTS, family=fam)
        fm = feasibility_margin(r, v, horizon=HORIZON, n_points=N_POINTS, family=fam)
        return u1r, u2r, dm, fm

    return jax.vmap(one)(refs, vehs, family)


def _d_slack(u1r, u2r, v: VehicleParams):
    U1f, U1r = v.F_fwd / v.m, v.F_rev / v.m
    U2 = min(v.F_fwd, v.F_rev) * v.l / v.J
    return np.minimum(np.minimum((U1f - u1r) / U1f, (u1r + U1r) / U1r), (U2 - np.abs(u2r)) / U2)


def _fans(u1r, u2r, v: VehicleParams):
    a, b = v.m * u1r, v.J * u2r / v.l
    return (a + b) / 2, (a - b) / 2


def _check(refs, vehs, fams):
    u1r, u2r, dm, fm = (np.asarray(a) for a in _margins(stack_trees(refs), stack_trees(vehs), np.asarray(fams)))
    for i, (r, v, fam) in enumerate(zip(refs, vehs, fams, strict=True)):
        ctx = f"reference={r!r}, vehicle={v!r}, family={fam}, horizon={HORIZON}, n_points={N_POINTS}"
        a, b = u1r[i], u2r[i]
        if not (np.isfinite(a).all() and np.isfinite(b).all()):
            continue  # ||f_r|| = 0 on the grid: theta_r undefined (MODEL.md §2), margins are not defined
        U1f, U1r = v.F_fwd / v.m, v.F_rev / v.m
        U2 = min(v.F_fwd, v.F_rev) * v.l / v.J
        outside_box = (a >= U1f) | (a <= -U1r) | (np.abs(b) >= U2)
        Fs, Fp = _fans(a, b, v)
        outside_fans = (Fs > v.F_fwd) | (Fs < -v.F_rev) | (Fp > v.F_fwd) | (Fp < -v.F_rev)
        Fs_s = np.minimum((v.F_fwd - Fs) / v.F_fwd, (Fs + v.F_rev) / v.F_rev)
        Fp_s = np.minimum((v.F_fwd - Fp) / v.F_fwd, (Fp + v.F_rev) / v.F_rev)
        d_ref, f_ref = _d_slack(a, b, v).min(), np.minimum(Fs_s, Fp_s).min()
        problems = []
        if abs(dm[i] - d_ref) > TOL * max(1.0, abs(d_ref)):
            problems.append(f"d-margin {dm[i]!r} != min pointwise slack {d_ref!r}")
        if abs(fm[i] - f_ref) > TOL * max(1.0, abs(f_ref)):
            problems.append(f"feasibility margin {fm[i]!r} != min pointwise slack {f_ref!r}")
        if dm[i] < -TOL and not outside_box.any():
            problems.append(f"d-margin {dm[i]} < 0 but (u1r, u2r) stays inside the D-box on the grid")
        if dm[i] > TOL and outside_box.any():
            problems.append(
                f"d-margin {dm[i]} > 0 but (u1r, u2r) leaves the D-box at t index {np.flatnonzero(outside_box)[:3]}"
            )
        if fm[i] < -TOL and not outside_fans.any():
            problems.append(f"feasibility margin {fm[i]} < 0 but every fan force is within [-F_rev, F_fwd]")
        if fm[i] > TOL and outside_fans.any():
            problems.append(f"feasibility margin {fm[i]} > 0 but a fan force leaves [-F_rev, F_fwd]")
        if dm[i] >= 0 and not fm[i] >= dm[i] - TOL:
            problems.append(f"D-feasible (d-margin {dm[i]}) but feasibility margin {fm[i]} < d-margin")
        if dm[i] > TOL and not fm[i] > 0:
            problems.append(f"D-feasible (d-margin {dm[i]}) but not feasible ({fm[i]})")
        if problems:
            note(ctx)
            for p in problems:
                note(p)
        assert not problems, problems
    return dm


families = st.lists(st.sampled_from([1.0, -1.0]), min_size=M, max_size=M)


@settings(max_examples=20, suppress_health_check=BATCH_HEALTH)
@given(
    st.lists(
        st.builds(
            Circle,
            radius=unit(0.2, 4.0),
            speed=unit(0.05, 1.5),
            cx=unit(-2, 2),
            cy=unit(-2, 2),
            phase=unit(-math.pi, math.pi),
        ),
        min_size=M,
        max_size=M,
    ),
    st.lists(vehicles(spread=0.5), min_size=M, max_size=M),
    families,
)
def test_circle_margins_agree_with_the_reference_inputs(refs, vehs, fams):
    _check(refs, vehs, fams)


@settings(max_examples=20, suppress_health_check=BATCH_HEALTH)
@given(
    st.lists(lissajous_candidates(), min_size=M, max_size=M),
    st.lists(vehicles(spread=0.5), min_size=M, max_size=M),
    families,
)
def test_lissajous_margins_agree_with_the_reference_inputs(refs, vehs, fams):
    _check(refs, vehs, fams)


def test_both_signs_of_the_margin_occur():
    """Non-vacuity: the circle strategy's range spans D-feasible and non-D-feasible references
    (MODEL.md §7: at the defaults D-feasible for R >= 0.8 m at v = 0.5 m/s)."""
    refs = [Circle(0.5, 0.5), Circle(0.8, 0.5), Circle(2.0, 0.5), Circle(2.0, 1.2)] * (M // 4)
    dm = _check(refs, [VehicleParams()] * M, [1.0] * M)
    assert dm[0] < 0 < dm[1] < 0.05 < dm[2] and dm[3] < 0
