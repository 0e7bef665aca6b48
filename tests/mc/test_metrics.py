"""The block update of the last-exceedance grids equals the per-sample update, exactly."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from hovercraft_jax.mc.metrics import last_exceed_update


def test_block_update_equals_sample_by_sample_and_the_definition():
    rng = np.random.default_rng(0)
    n, T, B, blocks = 37, 11, 25, 4
    thr = np.sort(rng.uniform(0.2, 1, T))
    e = rng.uniform(0, 1.2, (blocks * B, n))
    e[:, :5] *= 0.1  # five vehicles never above the lowest threshold
    live = rng.uniform(size=(blocks * B, n)) > 0.1
    t = np.arange(blocks * B) * 0.04
    seq = jnp.full((n, T), -1.0)
    for k in range(blocks * B):  # B = 1: the per-sample update
        seq = last_exceed_update(
            seq, jnp.asarray(t[k : k + 1]), jnp.asarray(e[k : k + 1]), jnp.asarray(live[k : k + 1]), jnp.asarray(thr)
        )
    blk = jnp.full((n, T), -1.0)
    for b in range(blocks):
        s = slice(b * B, (b + 1) * B)
        blk = last_exceed_update(blk, jnp.asarray(t[s]), jnp.asarray(e[s]), jnp.asarray(live[s]), jnp.asarray(thr))
    # the definition: the last time a live value exceeded each threshold, -1 if never
    hit = live[:, :, None] & (e[:, :, None] > thr[None, None, :])
    want = np.where(hit.any(axis=0), t[::-1][np.argmax(hit[::-1], axis=0)], -1.0)
    np.testing.assert_array_equal(np.asarray(seq), want)
    np.testing.assert_array_equal(np.asarray(blk), want)
    assert (want >= 0).any() and (want < 0).any()  # both cases occur
