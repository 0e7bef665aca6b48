"""The interval primitives of the certificate: every operation encloses ``mpmath.iv``'s range and
the exact value at a point on 10^4 random boxes (a 10^6-box run is logged in
``results/certify/interval_enclosure.txt``), the check finds an unsound enclosure, and the
closed-form cases hold."""

from __future__ import annotations

import numpy as np
import pytest
from mpmath import iv, mp

from hovercraft_jax.analyses.certify import FloatInterval, icos, iexp, isin, isqr, isqrt, mean_value

from .certify_enclosure import OPS, check, failures, random_boxes


def test_every_primitive_encloses_mpmath_and_the_exact_value_on_ten_thousand_boxes():
    result = check(10_000, seed=0)
    assert set(result) == set(OPS)
    assert all(r == (0, 0) for r in result.values()), result


def _nearest_sin(x: FloatInterval) -> FloatInterval:
    """An unsound sine: the ends' values only, rounded to nearest (misses a crest inside)."""
    a, b = np.sin(x.lo), np.sin(x.hi)
    return FloatInterval(np.minimum(a, b), np.maximum(a, b))


def _nearest_add(a: FloatInterval, b: FloatInterval) -> FloatInterval:
    """An unsound sum: rounded to nearest, not outward."""
    return FloatInterval(a.lo + b.lo, a.hi + b.hi)


def test_the_check_finds_an_enclosure_that_misses_a_crest_or_rounds_to_nearest():
    rng = np.random.default_rng(1)
    x = random_boxes(rng, 2000)
    crest_missed, _ = failures(_nearest_sin, lambda a: iv.sin(a) if isinstance(a, iv.mpf) else mp.sin(a), [x], [x.lo])
    assert crest_missed > 50  # boxes up to 10 rad wide: many hold a crest or a trough
    y = random_boxes(rng, 2000)
    rounded, _ = failures(_nearest_add, lambda a, b: a + b, [x, y], [x.lo, y.lo])
    assert rounded > 50  # an inexact sum rounded to nearest lies below the exact one about half the time


def test_closed_form_cases():
    whole = isin(FloatInterval(0.0, 2 * np.pi))
    assert (whole.lo, whole.hi) == (-1.0, 1.0)
    crest = icos(FloatInterval(-1e-300, 1e-300))
    assert crest.hi == 1.0 and crest.lo < 1.0
    left, right = isin(FloatInterval(0.0, 1.0)), isin(FloatInterval(-1.0, 0.0))
    assert left.lo <= 0.0 <= right.hi and left.hi >= np.sin(1.0) and right.lo <= -np.sin(1.0)  # odd symmetry
    q = FloatInterval(1.0, 2.0) / FloatInterval(-1.0, 1.0)
    assert (q.lo, q.hi) == (-np.inf, np.inf)  # a divisor holding 0: unbounded
    s = isqr(FloatInterval(-2.0, 1.0))
    assert s.lo == 0.0 and s.hi >= 4.0  # x * x would give [-2, 4]
    assert isqrt(FloatInterval(4.0, 9.0)).contains([2.0, 3.0]).all()
    assert iexp(FloatInterval(0.0, 0.0)).contains(1.0)
    with pytest.raises(ValueError, match="lo <= hi"):
        FloatInterval(2.0, 1.0)


def test_floats_pass_through_and_an_array_left_operand_gives_an_interval():
    assert isin(0.5) == np.sin(0.5) and isqr(3.0) == 9.0
    z = np.array([1.0, 2.0]) + FloatInterval(0.0, 1.0)
    assert isinstance(z, FloatInterval) and z.shape == (2,) and z.contains([1.5, 2.5]).all()


def test_the_mean_value_form_encloses_the_range_and_shrinks_quadratically():
    """f(z) = z0 isin(z1): its exact range on small boxes, from a fine grid of exact values, lies in
    the mean-value form; the form's excess over the range falls ~4x when the box halves."""

    def f(z):
        return [z[0] * isin(z[1])]

    def jac(z):
        return [[isin(z[1]), z[0] * icos(z[1])]]

    excess = []
    for half in (0.02, 0.01):
        box = [FloatInterval(1.3 - half, 1.3 + half), FloatInterval(0.7 - half, 0.7 + half)]
        (y,) = mean_value(f, jac, box)
        g0, g1 = np.meshgrid(np.linspace(box[0].lo, box[0].hi, 41), np.linspace(box[1].lo, box[1].hi, 41))
        with mp.workprec(113):
            vals = [
                mp.mpf(a) * mp.sin(mp.mpf(b)) for a, b in zip(g0.ravel().tolist(), g1.ravel().tolist(), strict=True)
            ]
        assert mp.mpf(float(y.lo)) <= min(vals) and max(vals) <= mp.mpf(float(y.hi))
        excess.append(float(y.hi - y.lo) - float(max(vals) - min(vals)))
    assert 3.0 < excess[0] / excess[1] < 5.0, excess
