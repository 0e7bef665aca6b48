"""The vectorised sin/cos/wrap against high-precision references, in ulps (thresholds fixed in
core/trig.py's docstring before this test was run on them)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hovercraft_jax.core import trig


def _ulps(got: np.ndarray, truth: np.ndarray, dtype) -> float:
    """Max |got - truth| in units of the last place of the true value in ``dtype``."""
    spacing = np.spacing(np.abs(truth).astype(dtype)).astype(np.longdouble)
    return float(np.max(np.abs(got.astype(np.longdouble) - truth) / spacing))


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize(("limit", "max_ulp"), [(100.0, 2.0), (1e4, 3.0)])
def test_sincos_within_stated_ulps(dtype, limit, max_ulp):
    rng = np.random.default_rng(7)
    x = rng.uniform(-limit, limit, 100_000).astype(dtype)
    # the hard cases: multiples of pi/2 and pi/4 and their neighbours
    k = np.arange(-int(limit / 1.6), int(limit / 1.6), max(1, int(limit / 1.6) // 500))
    special = (k[:, None] * np.pi / 4).astype(dtype)
    x = np.concatenate(
        [x, special.ravel(), np.nextafter(special, np.inf).ravel(), np.nextafter(special, -np.inf).ravel()]
    )
    s, c = (np.asarray(a) for a in jax.jit(trig.sincos)(jnp.asarray(x)))
    xl = x.astype(np.longdouble)  # float32: exact in float64; float64: the x87 80-bit sinl
    ts, tc = np.sin(xl), np.cos(xl)
    assert s.dtype == dtype and c.dtype == dtype
    assert _ulps(s, ts, dtype) <= max_ulp
    assert _ulps(c, tc, dtype) <= max_ulp
    assert np.all(np.abs(s) <= 1) and np.all(np.abs(c) <= 1)
    np.testing.assert_array_equal(np.asarray(jax.jit(trig.sin)(x)), s)  # one home
    np.testing.assert_array_equal(np.asarray(jax.jit(trig.cos)(x)), c)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_sincos_symmetries_and_exact_points(dtype):
    x = np.linspace(0, 50, 20001).astype(dtype)
    s, c = (np.asarray(a) for a in trig.sincos(jnp.asarray(x)))
    sn, cn = (np.asarray(a) for a in trig.sincos(jnp.asarray(-x)))
    np.testing.assert_array_equal(sn, -s)  # odd
    np.testing.assert_array_equal(cn, c)  # even
    s0, c0 = trig.sincos(jnp.zeros((), dtype))
    assert float(s0) == 0.0 and float(c0) == 1.0
    eps = np.finfo(dtype).eps
    assert np.max(np.abs(s.astype(float) ** 2 + c.astype(float) ** 2 - 1)) <= 4 * eps  # Pythagoras


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_wrap_angle_is_the_remainder_into_minus_pi_pi(dtype):
    rng = np.random.default_rng(3)
    a = np.concatenate([rng.uniform(-60, 60, 50_000), [np.pi, -np.pi, 3 * np.pi, -3 * np.pi, 0.0]]).astype(dtype)
    w = np.asarray(trig.wrap_angle(jnp.asarray(a)))
    assert w.dtype == dtype
    pi = dtype(np.pi)
    assert np.all(w > -pi) and np.all(w <= pi)
    # exact reference: the float64 (longdouble) remainder of the same input
    al = a.astype(np.longdouble)
    two_pi = 2 * np.longdouble("3.14159265358979323846264338327950288")  # pi to 64 bits, not float64's
    ref = al - two_pi * np.round(al / two_pi)
    diff = np.abs(w.astype(np.longdouble) - ref)
    diff = np.minimum(diff, np.abs(diff - two_pi))  # the two ends are the same angle
    assert float(np.max(diff)) <= 2 * float(np.spacing(dtype(np.pi)))
