"""The unrolled Threefry-2x32 of the noise stream gives jax.random's bits."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hovercraft_jax.core import threefry
from hovercraft_jax.core.disturbances import noise_sequence, sample_noise_words, unit_noise


def _keys(n: int) -> jax.Array:
    return jax.vmap(lambda i: jax.random.fold_in(jax.random.key(2013), i))(jnp.arange(n))


def test_hash_matches_the_published_known_answer():
    # Random123 known-answer test for threefry2x32_20: key = counter = 0 -> (0x6b200159, 0x99ba4efe)
    y1, y2 = threefry2x32_zero = threefry.threefry2x32(np.uint32(0), np.uint32(0), np.uint32(0), np.uint32(0))
    assert (int(y1), int(y2)) == (0x6B200159, 0x99BA4EFE), threefry2x32_zero
    # and key = counter = all ones -> (0x1cb996fc, 0xbb002be7)
    m = np.uint32(0xFFFFFFFF)
    y1, y2 = threefry.threefry2x32(m, m, m, m)
    assert (int(y1), int(y2)) == (0x1CB996FC, 0xBB002BE7)


def test_fold_in_is_jax_random_fold_in():
    keys = _keys(300)
    for data in (0, 1, 499, 2**31 + 5, 2**32 - 1):
        a = jax.random.key_data(jax.vmap(jax.random.fold_in, (0, None))(keys, data))
        b = jax.random.key_data(jax.vmap(threefry.fold_in, (0, None))(keys, jnp.uint32(data)))
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


@pytest.mark.parametrize("dtype", [jnp.float32, jnp.float64])
def test_uniform_and_sample_noise_are_jax_random_bit_for_bit(dtype):
    keys = _keys(200)
    ks = jnp.arange(0, 5000, 97)

    def ref(key, k):
        return jax.random.uniform(jax.random.fold_in(key, k), (6,), dtype, -1.0, 1.0)

    want = np.asarray(jax.jit(jax.vmap(jax.vmap(ref, (None, 0)), (0, None)))(keys, ks))  # (200, K, 6)
    per_key = np.asarray(
        jax.jit(jax.vmap(jax.vmap(lambda key, k: unit_noise(threefry.fold_in(key, k), dtype), (None, 0)), (0, None)))(
            keys, ks
        )
    )
    k1, k2 = threefry.key_words(keys)
    batch = np.asarray(jax.jit(jax.vmap(lambda k: sample_noise_words(k1, k2, k, dtype)))(ks))  # (K, 6, 200)
    seq = np.asarray(noise_sequence(keys[3], 60, dtype))
    assert want.dtype == np.dtype(dtype)
    np.testing.assert_array_equal(per_key.view(np.uint8), want.view(np.uint8))
    np.testing.assert_array_equal(
        np.ascontiguousarray(np.transpose(batch, (2, 0, 1))).view(np.uint8), want.view(np.uint8)
    )
    np.testing.assert_array_equal(seq, np.asarray(jax.vmap(lambda k: ref(keys[3], k))(jnp.arange(60))))
    assert want.min() >= -1.0 and want.max() < 1.0
