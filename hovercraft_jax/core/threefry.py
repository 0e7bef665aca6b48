"""The noise stream's hash written out: Threefry-2x32 with its 20 rounds unrolled.

Bit for bit the stream of ``jax.random`` (default ``threefry2x32`` implementation,
``jax_threefry_partitionable`` on, the default since JAX 0.5): :func:`fold_in` is
``jax.random.fold_in`` and :func:`uniform` is ``jax.random.uniform`` for a 1-D shape.
Why a copy of the hash: XLA:CPU lowers ``jax.random``'s hash to a *rolled* loop of five
iterations (``fori_loop``, to keep compile times low), a while loop inside the
vehicle loop that does not vectorise over vehicles; written out, the 20 rounds of
uint32 add/rotate/xor fuse into the step's kernels and vectorise (see
results/bench/NOTES.md).  ``tests/core/test_threefry.py`` checks the bits against
``jax.random`` in float32 and float64.

Reference: Salmon, Moraes, Dror, Shaw, "Parallel random numbers: as easy as 1, 2, 3",
SC 2011 (Threefry-2x32, 20 rounds, rotation constants and key-schedule parity
``0x1BD11BDA``).
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import partial
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

__all__ = [
    "threefry2x32",
    "fold_in_words",
    "uniform_words",
    "words_to_uniform",
    "derive_words",
    "key_words",
    "fold_in",
    "uniform",
]

#: rotation constants of the two alternating groups of four rounds
_ROTATIONS = ((13, 15, 26, 6), (17, 29, 16, 24))
#: key-schedule parity constant of Threefry-2x32
_PARITY = np.uint32(0x1BD11BDA)


def _rotl(x: jax.Array, r: int) -> jax.Array:
    return lax.bitwise_or(lax.shift_left(x, np.uint32(r)), lax.shift_right_logical(x, np.uint32(32 - r)))


@jax.jit
def threefry2x32(k1: Any, k2: Any, x1: Any, x2: Any) -> tuple[jax.Array, jax.Array]:
    """The Threefry-2x32 hash (20 rounds) of the counter words ``(x1, x2)`` under the key
    ``(k1, k2)``; uint32 arrays that broadcast; returns the two output words.

    Written in ``lax`` primitives on arrays of one shape (broadcast once at the start):
    the same operations as ``+``/``^`` on ``jnp`` arrays, but traced without ``jnp``'s
    per-operation dispatch, which made this hash a third of the engine's tracing time.  Jitted:
    called outside a trace (a key derived eagerly) it is one dispatch, not 90; inside one, XLA
    inlines it (the same kernels, the same bits)."""
    k1, k2, x1, x2 = jnp.broadcast_arrays(*(jnp.asarray(a, jnp.uint32) for a in (k1, k2, x1, x2)))
    ks = (k1, k2, lax.bitwise_xor(lax.bitwise_xor(k1, k2), jnp.full_like(k1, _PARITY)))
    add, xor = lax.add, lax.bitwise_xor
    x1 = add(x1, ks[0])
    x2 = add(x2, ks[1])
    for i in range(5):  # five groups of four rounds, a key injection after each
        for r in _ROTATIONS[i % 2]:
            x1 = add(x1, x2)
            x2 = xor(x1, _rotl(x2, r))
        x1 = add(x1, ks[(i + 1) % 3])
        x2 = add(add(x2, ks[(i + 2) % 3]), np.uint32(i + 1))
    return x1, x2


def fold_in_words(k1: Any, k2: Any, data: Any) -> tuple[jax.Array, jax.Array]:
    """The key words of ``jax.random.fold_in(key, data)`` for a key of words ``(k1, k2)`` and
    an integer ``data`` (0 <= data < 2**32): the hash of the counter ``(0, data)``."""
    return threefry2x32(k1, k2, np.uint32(0), jnp.asarray(data).astype(jnp.uint32))


def _combine(y1: jax.Array, y2: jax.Array, bits: int) -> jax.Array:
    """The random bits of one counter's hash ``(y1, y2)``: 32 bits the xor of the two
    words, 64 bits their concatenation (``jax.random.bits``, partitionable threefry)."""
    if bits not in (32, 64):
        raise ValueError(f"bits = {bits}: allowed is 32 or 64")
    if bits == 32:
        return lax.bitwise_xor(y1, y2)
    u = jnp.uint64
    return lax.bitwise_or(lax.shift_left(y1.astype(u), np.uint64(32)), y2.astype(u))


def _counter_words(k1: Any, k2: Any, n: int) -> tuple[jax.Array, jax.Array]:
    """The hashes of the counters ``(0, j)``, ``j < n``, under the key ``(k1, k2)`` (any shape
    ``S``), shape ``(n,) + S``, as ``jax.random.bits(key, (n,))`` hashes them: one elementwise
    array operation (the counters broadcast along the leading axis), which XLA vectorises; a
    stack of ``n`` separate words would not."""
    k1, k2 = jnp.asarray(k1, jnp.uint32), jnp.asarray(k2, jnp.uint32)
    j = lax.broadcasted_iota(jnp.uint32, (n,) + k1.shape, 0)
    return threefry2x32(k1[None], k2[None], np.uint32(0), j)


def words_to_uniform(y1: Any, y2: Any, dtype: Any, minval: float = 0.0, maxval: float = 1.0) -> jax.Array:
    """The uniform in ``[minval, maxval)`` that ``jax.random.uniform`` makes of one counter's
    hash words ``(y1, y2)`` (float32 or float64), elementwise: the mantissa bits of a float
    in [1, 2), minus one, scaled."""
    dtype = jnp.dtype(dtype)
    nbits, nmant = jnp.finfo(dtype).bits, jnp.finfo(dtype).nmant
    lo, hi = jnp.asarray(minval, dtype), jnp.asarray(maxval, dtype)
    w = _combine(jnp.asarray(y1, jnp.uint32), jnp.asarray(y2, jnp.uint32), nbits)
    uint = w.dtype.type
    one = np.array(1.0, dtype).view(uint)
    f = lax.bitcast_convert_type(lax.bitwise_or(lax.shift_right_logical(w, uint(nbits - nmant)), one), dtype)
    return jnp.maximum(lo, (f - jnp.asarray(1.0, dtype)) * (hi - lo) + lo)


def uniform_words(k1: Any, k2: Any, n: int, dtype: Any, minval: float, maxval: float) -> jax.Array:
    """``jax.random.uniform(key, (n,), dtype, minval, maxval)`` bit for bit (float32 or
    float64) for the key of words ``(k1, k2)`` (any shape ``S``), entry axis first: shape
    ``(n,) + S``."""
    return words_to_uniform(*_counter_words(k1, k2, n), dtype, minval, maxval)


def derive_words(k1: Any, k2: Any, paths: Sequence[tuple[int, ...]]) -> tuple[jax.Array, jax.Array]:
    """The hash words of the keys reached from the key ``(k1, k2)`` (any shape ``S``) along
    ``paths`` of counters, shape ``(len(paths),) + S`` each.

    Every derivation of ``jax.random`` with this key type is a hash of a counter ``(0, c)``
    under the parent key: ``fold_in(key, c)``, entry ``c`` of ``split(key, n)`` and word ``c``
    of ``uniform(key, (n,))`` (whose value is :func:`words_to_uniform` of the words).  So a
    path ``(c1, c2, ...)`` names a key (or a word) of such a tree, e.g. ``uniform(split(
    fold_in(key, 1), 4)[0], (3,))[2]`` is the path ``(1, 0, 2)``.  The tree is evaluated one
    depth at a time, each depth *one* hash over all its nodes (instead of one per
    ``jax.random`` call: on the CPU each of those is a rolled loop, an XLA kernel of its own
    to compile)."""
    paths = tuple(tuple(int(c) for c in p) for p in paths)
    if not paths or any(not p or min(p) < 0 or max(p) >= 2**32 for p in paths):
        raise ValueError(f"paths = {paths!r}: allowed is a non-empty list of non-empty paths of counters in [0, 2**32)")
    return _derive(k1, k2, paths=paths)


@partial(jax.jit, static_argnames=("paths",))
def _derive(k1: Any, k2: Any, *, paths: tuple[tuple[int, ...], ...]) -> tuple[jax.Array, jax.Array]:
    k1, k2 = jnp.asarray(k1, jnp.uint32), jnp.asarray(k2, jnp.uint32)
    level = {(): 0}  # the nodes of the previous depth, by their row in (y1, y2)
    y1, y2 = k1[None], k2[None]
    out1, out2, rows = [], [], {}
    for depth in range(1, max(len(p) for p in paths) + 1):
        nodes = sorted({p[:depth] for p in paths if len(p) >= depth})
        parent = np.array([level[q[:-1]] for q in nodes])
        ctr = np.array([q[-1] for q in nodes], np.uint32).reshape((-1,) + (1,) * k1.ndim)
        y1, y2 = threefry2x32(y1[parent], y2[parent], np.uint32(0), ctr)
        level = {q: i for i, q in enumerate(nodes)}
        rows.update({q: (len(out1), i) for i, q in enumerate(nodes)})
        out1.append(y1)
        out2.append(y2)
    start = np.cumsum([0] + [len(o) for o in out1])
    pick = np.array([start[rows[p][0]] + rows[p][1] for p in paths])
    return jnp.concatenate(out1)[pick], jnp.concatenate(out2)[pick]


def key_words(key: jax.Array) -> tuple[jax.Array, jax.Array]:
    """The two uint32 words of a typed threefry key (or an array of keys)."""
    kd = jax.random.key_data(key)
    return kd[..., 0], kd[..., 1]


def fold_in(key: jax.Array, data: Any) -> jax.Array:
    """``jax.random.fold_in(key, data)`` for a typed threefry key: a typed key (jitted, as
    :func:`threefry2x32`).  A Python ``int`` ``data`` (0 <= data < 2**32) is made a uint32
    first, as ``jax.random.fold_in`` makes it: passed to a jitted function as it is, an int of
    2**31 or more overflows the int32 that a Python int becomes without x64."""
    if isinstance(data, int):
        if not 0 <= data < 2**32:
            raise ValueError(f"data = {data}: allowed is an integer in [0, 2**32)")
        data = np.uint32(data)
    return _fold_in(key, data)


@jax.jit
def _fold_in(key: jax.Array, data: Any) -> jax.Array:
    y1, y2 = fold_in_words(*key_words(key), data)
    return jax.random.wrap_key_data(jnp.stack([y1, y2], axis=-1))


def uniform(key: jax.Array, n: int, dtype: Any, minval: float, maxval: float) -> jax.Array:
    """``jax.random.uniform(key, (n,), dtype, minval, maxval)``, bit for bit, shape ``(n,)``
    (or ``key.shape + (n,)``)."""
    return jnp.moveaxis(uniform_words(*key_words(key), n, dtype, minval, maxval), 0, -1)
