"""Vectorisable sine and cosine: Cody-Waite range reduction and minimax polynomials.

XLA:CPU lowers ``jnp.sin``/``jnp.cos`` to scalar libm calls (``sinf``, ``cosf``,
``sincosf``; ``nm`` of its object code shows them), one call per element, and
``jnp.remainder`` to scalar ``fmodf``; in the vehicle loop they were about a fifth of a
step.  Written as arithmetic, the same functions become part of the step's fused
kernels and vectorise (8 float32 lanes with AVX2).  See results/bench/NOTES.md.

:func:`sincos` reduces ``x = k pi/2 + r`` with ``|r| <= pi/4`` (``k`` rounded to nearest;
pi/2 split in parts with trailing zero bits, so ``k * part`` is exact for the ``k`` of the stated domain),
evaluates the polynomials of sin and cos on ``r`` and picks signs and order from ``k mod 4``.

- float64: the coefficients of fdlibm's ``__kernel_sin``/``__kernel_cos`` (Sun
  Microsystems, 1993; degree 13 and 14; the error of each polynomial below 2**-58 on
  [-pi/4, pi/4]), pi/2 in four parts (fdlibm's ``pio2_1``, ``pio2_2``, ``pio2_3`` of 33 bits and
  ``pio2_3t``: pi/2 to about 2**-150, so a result near a zero crossing keeps its digits);
- float32: the coefficients of Cephes ``sinf``/``cosf`` (S. Moshier; degree 7 and 8),
  pi/2 in four parts of 8, 12, 12 and 24 bits (Cephes' three ``DP`` constants do not carry
  enough bits of pi/2 for results near a zero crossing).

Accuracy, measured by ``tests/core/test_trig.py`` (the reference: ``numpy.sin`` in
``numpy.longdouble``, 64-bit mantissa, for float64; in float64 for float32): at most 2 ulp
for ``|x| <= 100`` and 3 ulp for ``|x| <= 1e4`` in both precisions (``jnp.sin``: 0.56 ulp);
about 1.5 ulp is typical, from the polynomial's rounding.  Outside that domain the result
stays in [-1, 1] and loses accuracy slowly as ``|x|`` grows.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

__all__ = ["sincos", "sin", "cos", "wrap_angle"]

# float64: fdlibm (k_sin.c, k_cos.c, e_rem_pio2.c)
_S64 = (
    -1.66666666666666324348e-01,
    8.33333333332248946124e-03,
    -1.98412698298579493134e-04,
    2.75573137070700676789e-06,
    -2.50507602534068634195e-08,
    1.58969099521155010221e-10,
)
_C64 = (
    4.16666666666666019037e-02,
    -1.38888888888741095749e-03,
    2.48015872894767294178e-05,
    -2.75573143513906633035e-07,
    2.08757232129817482790e-09,
    -1.13596475577881948265e-11,
)
_PIO2_64 = (
    1.57079632673412561417e00,
    6.07710050630396597660e-11,
    2.02226624871116645580e-21,
    8.47842766036889956997e-32,
)
# float32: Cephes sinf.c / cosf.c
_S32 = (-1.6666654611e-1, 8.3321608736e-3, -1.9515295891e-4)
_C32 = (4.166664568298827e-2, -1.388731625493765e-3, 2.443315711809948e-5)
_PIO2_32 = (1.5703125, 4.837512969970703e-4, 7.549533620476723e-08, 2.5633440682570896e-12)


def _horner(z: jax.Array, coeffs: tuple[float, ...]) -> jax.Array:
    acc = jnp.asarray(coeffs[-1], z.dtype)
    for c in coeffs[-2::-1]:
        acc = acc * z + jnp.asarray(c, z.dtype)
    return acc


def sincos(x: Any) -> tuple[jax.Array, jax.Array]:
    """``(sin x, cos x)`` of an array ``x`` [rad] (float32 or float64), elementwise."""
    x = jnp.asarray(x)
    if not jnp.issubdtype(x.dtype, jnp.floating):
        x = x.astype(jnp.result_type(float))
    dt = x.dtype
    wide = dt == jnp.float64
    parts = _PIO2_64 if wide else _PIO2_32
    k = jnp.round(x * jnp.asarray(2 / np.pi, dt))
    r = x
    for p in parts:
        r = r - k * jnp.asarray(p, dt)
    z = r * r
    if wide:
        s = r + (r * z) * _horner(z, _S64)
        hz = 0.5 * z
        w = 1.0 - hz
        c = w + (((1.0 - w) - hz) + (z * z) * _horner(z, _C64))
    else:
        s = r + (r * z) * _horner(z, _S32)
        c = (1.0 - 0.5 * z) + (z * z) * _horner(z, _C32)
    q = k.astype(jnp.int32) & 3
    swap = (q & 1) == 1
    sin_x = jnp.where(swap, c, s)
    cos_x = jnp.where(swap, s, c)
    sin_x = jnp.where(q >= 2, -sin_x, sin_x)
    cos_x = jnp.where((q == 1) | (q == 2), -cos_x, cos_x)
    return sin_x, cos_x


def sin(x: Any) -> jax.Array:
    """``sin x`` through :func:`sincos`."""
    return sincos(x)[0]


def cos(x: Any) -> jax.Array:
    """``cos x`` through :func:`sincos`."""
    return sincos(x)[1]


def wrap_angle(angle: Any) -> jax.Array:
    """An angle [rad] mapped into (-pi, pi]: ``angle - 2 pi k`` with ``k`` the nearest integer
    to ``angle / (2 pi)`` (2 pi in the parts of :func:`sincos`, times four), then a
    half-turn correction at the ends; arithmetic only (``jnp.remainder`` is a scalar ``fmod``
    call on the CPU)."""
    a = jnp.asarray(angle)
    dt = a.dtype
    parts = _PIO2_64 if dt == jnp.float64 else _PIO2_32
    pi = jnp.asarray(np.pi, dt)
    k = jnp.round(a * jnp.asarray(1 / (2 * np.pi), dt))
    w = a
    for p in parts:
        w = w - k * jnp.asarray(4 * p, dt)
    w = jnp.where(w > pi, w - 2 * pi, w)
    return jnp.where(w <= -pi, w + 2 * pi, w)
