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


def _jax_random_path(key: jax.Array, path: tuple[int, ...]) -> jax.Array:
    """The key ``jax.random`` reaches along a counter path: ``fold_in`` at every step."""
    for c in path:
        key = jax.random.fold_in(key, c)
    return jax.random.key_data(key)


def test_derive_words_is_a_chain_of_jax_random_fold_ins():
    keys = _keys(40)
    paths = [(3,), (1, 0, 2), (1, 0), (0, 0, 0), (2, 5), (1, 0, 2)]  # mixed depths, shared prefixes, a repeat
    y1, y2 = threefry.derive_words(*threefry.key_words(keys), paths)
    assert y1.shape == y2.shape == (len(paths), 40)
    for i, p in enumerate(paths):
        want = np.asarray(jax.vmap(lambda k, p=p: _jax_random_path(k, p))(keys))
        np.testing.assert_array_equal(np.asarray(y1[i]), want[:, 0])
        np.testing.assert_array_equal(np.asarray(y2[i]), want[:, 1])


@pytest.mark.parametrize("dtype", [jnp.float32, jnp.float64])
def test_split_and_uniform_are_paths_of_the_tree(dtype):
    # the identities derive_words rests on: entry j of split(key, n) and word j of uniform(key, (n,))
    # (and the one word of uniform(key, ())) are the hash of the counter (0, j)
    key = _keys(3)[2]
    k1, k2 = threefry.key_words(key)
    split = np.asarray(jax.random.key_data(jax.random.split(key, 4)))
    y1, y2 = threefry.derive_words(k1, k2, [(j,) for j in range(4)])
    np.testing.assert_array_equal(np.stack([y1, y2], -1), split)
    sub = jax.random.split(key, 4)[1]
    want = np.asarray(jax.random.uniform(sub, (5,), dtype))
    # [0, 1) as the draws use it: (f - 1) * 1 + 0 is exact whether or not XLA fuses the multiply-add
    tree = jax.jit(
        lambda a, b: threefry.words_to_uniform(*threefry.derive_words(a, b, [(1, j) for j in range(5)]), dtype)
    )
    got = np.asarray(tree(k1, k2))
    np.testing.assert_array_equal(got.view(np.uint8), want.view(np.uint8))
    scalar = threefry.words_to_uniform(*threefry.derive_words(k1, k2, [(0,)]), dtype)[0]
    assert np.asarray(scalar).tobytes() == np.asarray(jax.random.uniform(key, (), dtype)).tobytes()


def test_derive_words_rejects_bad_paths():
    for bad in ([], [()], [(1, -1)], [(2**32,)]):
        with pytest.raises(ValueError, match="paths"):
            threefry.derive_words(np.uint32(1), np.uint32(2), bad)
