"""Every key is jax.random's, in the CLI's float32 mode (x64 off) as in the suite's x64 mode: a
Python int tag of 2**31 or more (the analysis tags) once overflowed the int32 of a jitted
argument without x64."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from hovercraft_jax.core import threefry
from hovercraft_jax.core.keys import ANALYSES, STREAMS, analysis_key, stream, vehicle_key

MODES = pytest.mark.parametrize("x64", [False, True], ids=["float32-mode", "x64-mode"])


def _data(key: jax.Array) -> np.ndarray:
    return np.asarray(jax.random.key_data(key))


@MODES
def test_analysis_key_is_two_jax_random_fold_ins(x64):
    with jax.enable_x64(x64):
        for cell in (0, 3, 10):
            want = jax.random.fold_in(jax.random.fold_in(jax.random.key(2013), ANALYSES["tail"]), cell)
            np.testing.assert_array_equal(_data(analysis_key(2013, "tail", cell)), _data(want))


@MODES
def test_vehicle_key_and_streams_are_jax_random_fold_ins(x64):
    with jax.enable_x64(x64):
        want = jax.random.fold_in(jax.random.fold_in(jax.random.key(77), 3), 1234)
        np.testing.assert_array_equal(_data(vehicle_key(77, 3, 1234)), _data(want))
        for name, tag in STREAMS.items():
            np.testing.assert_array_equal(_data(stream(want, name)), _data(jax.random.fold_in(want, tag)))


@MODES
def test_fold_in_takes_every_uint32_python_int_and_refuses_the_rest(x64):
    key = jax.random.key(5)
    with jax.enable_x64(x64):
        for data in (0, 2**31 - 1, 2**31, 0xFFFF0001, 2**32 - 1):
            np.testing.assert_array_equal(_data(threefry.fold_in(key, data)), _data(jax.random.fold_in(key, data)))
        for bad in (-1, 2**32):
            with pytest.raises(ValueError, match=r"allowed is an integer in \[0, 2\*\*32\)"):
                threefry.fold_in(key, bad)
