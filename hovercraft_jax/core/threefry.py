"""The noise stream's hash written out: Threefry-2x32 with its 20 rounds unrolled.

Bit for bit the stream of ``jax.random`` (default ``threefry2x32`` implementation,
``jax_threefry_partitionable`` on, the default since JAX 0.5): :func:`fold_in` is
``jax.random.fold_in`` and :func:`uniform` is ``jax.random.uniform`` for a 1-D shape.
Why a copy of the hash: XLA:CPU lowers ``jax.random``'s hash to a *rolled* loop of five
iterations (``fori_loop``, to keep compile times low), a while loop inside the
vehicle loop that does not vectorise over vehicles; written out, the 20 rounds of
uint32 add/rotate/xor fuse into the step's kernels and vectorise (see
results/benchmarks.md).  ``tests/core/test_threefry.py`` checks the bits against
``jax.random`` in float32 and float64.

Reference: Salmon, Moraes, Dror, Shaw, "Parallel random numbers: as easy as 1, 2, 3",
SC 2011 (Threefry-2x32, 20 rounds, rotation constants and key-schedule parity
``0x1BD11BDA``).
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

__all__ = ["threefry2x32", "fold_in_words", "random_words", "uniform_words", "key_words", "fold_in", "uniform"]

#: rotation constants of the two alternating groups of four rounds
_ROTATIONS = ((13, 15, 26, 6), (17, 29, 16, 24))
#: key-schedule parity constant of Threefry-2x32
_PARITY = np.uint32(0x1BD11BDA)


def _rotl(x: jax.Array, r: int) -> jax.Array:
    return jax.lax.shift_left(x, np.uint32(r)) | jax.lax.shift_right_logical(x, np.uint32(32 - r))


def threefry2x32(k1: Any, k2: Any, x1: Any, x2: Any) -> tuple[jax.Array, jax.Array]:
    """The Threefry-2x32 hash (20 rounds) of the counter words ``(x1, x2)`` under the key
    ``(k1, k2)``; uint32 arrays that broadcast; returns the two output words."""
    u = jnp.uint32
    k1, k2 = jnp.asarray(k1, u), jnp.asarray(k2, u)
    ks = (k1, k2, k1 ^ k2 ^ _PARITY)
    x1 = jnp.asarray(x1, u) + ks[0]
    x2 = jnp.asarray(x2, u) + ks[1]
    for i in range(5):  # five groups of four rounds, a key injection after each
        for r in _ROTATIONS[i % 2]:
            x1 = x1 + x2
            x2 = x1 ^ _rotl(x2, r)
        x1 = x1 + ks[(i + 1) % 3]
        x2 = x2 + ks[(i + 2) % 3] + np.uint32(i + 1)
    return x1, x2


def fold_in_words(k1: Any, k2: Any, data: Any) -> tuple[jax.Array, jax.Array]:
    """The key words of ``jax.random.fold_in(key, data)`` for a key of words ``(k1, k2)`` and
    an integer ``data`` (0 <= data < 2**32): the hash of the counter ``(0, data)``."""
    return threefry2x32(k1, k2, np.uint32(0), jnp.asarray(data).astype(jnp.uint32))


def random_words(k1: Any, k2: Any, n: int, bits: int) -> jax.Array:
    """``n`` words of ``bits`` (32 or 64) random bits of the key of words ``(k1, k2)`` (any
    shape ``S``), as ``jax.random.bits(key, (n,))`` gives them, shape ``(n,) + S``: word ``j``
    from the hash of the counter ``(0, j)`` (32 bits: the xor of the two output words; 64:
    their concatenation).  One elementwise array operation (the counters broadcast along the
    leading axis), which XLA vectorises; a stack of ``n`` separate words would not."""
    if bits not in (32, 64):
        raise ValueError(f"bits = {bits}: allowed is 32 or 64")
    k1, k2 = jnp.asarray(k1, jnp.uint32), jnp.asarray(k2, jnp.uint32)
    j = jax.lax.broadcasted_iota(jnp.uint32, (n,) + k1.shape, 0)
    y1, y2 = threefry2x32(k1[None], k2[None], np.uint32(0), j)
    if bits == 32:
        return y1 ^ y2
    u = jnp.uint64
    return jax.lax.shift_left(y1.astype(u), np.uint64(32)) | y2.astype(u)


def uniform_words(k1: Any, k2: Any, n: int, dtype: Any, minval: float, maxval: float) -> jax.Array:
    """``jax.random.uniform(key, (n,), dtype, minval, maxval)`` bit for bit (float32 or
    float64) for the key of words ``(k1, k2)`` (any shape ``S``), entry axis first: shape
    ``(n,) + S``; the mantissa bits of a float in [1, 2), minus one, scaled."""
    dtype = jnp.dtype(dtype)
    nbits, nmant = jnp.finfo(dtype).bits, jnp.finfo(dtype).nmant
    lo, hi = jnp.asarray(minval, dtype), jnp.asarray(maxval, dtype)
    w = random_words(k1, k2, n, nbits)
    uint = w.dtype.type
    one = np.array(1.0, dtype).view(uint)
    f = jax.lax.bitcast_convert_type(jax.lax.shift_right_logical(w, uint(nbits - nmant)) | one, dtype)
    return jnp.maximum(lo, (f - jnp.asarray(1.0, dtype)) * (hi - lo) + lo)


def key_words(key: jax.Array) -> tuple[jax.Array, jax.Array]:
    """The two uint32 words of a typed threefry key (or an array of keys)."""
    kd = jax.random.key_data(key)
    return kd[..., 0], kd[..., 1]


def fold_in(key: jax.Array, data: Any) -> jax.Array:
    """``jax.random.fold_in(key, data)`` for a typed threefry key: a typed key."""
    y1, y2 = fold_in_words(*key_words(key), data)
    return jax.random.wrap_key_data(jnp.stack([y1, y2], axis=-1))


def uniform(key: jax.Array, n: int, dtype: Any, minval: float, maxval: float) -> jax.Array:
    """``jax.random.uniform(key, (n,), dtype, minval, maxval)``, bit for bit, shape ``(n,)``
    (or ``key.shape + (n,)``)."""
    return jnp.moveaxis(uniform_words(*key_words(key), n, dtype, minval, maxval), 0, -1)
