"""All of one vehicle's random inputs as numbers, and their standard-normal representation.

A Monte Carlo vehicle is a deterministic function of its random inputs: the uniforms of
its draws (:class:`~hovercraft_jax.mc.draws.VehicleUniforms`: vehicle and gain spreads,
disturbance, start, fans) and its unit measurement noise ``u_k`` (MODEL.md §1 eq. 7:
``nu_k = amplitude * u_k``, ``u_k`` uniform in ``[-1, 1]^6``).  :class:`VehicleInputs`
holds them (those a vehicle key draws are its draws' uniforms,
:func:`~hovercraft_jax.mc.draws.vehicle_uniforms`, and the unit noise of its ``noise`` stream,
:func:`~hovercraft_jax.core.disturbances.noise_sequence`), and :func:`inputs_from_normal` maps a
standard-normal vector ``z`` onto them (each uniform in ``[0, 1)`` is ``Phi(z_i)``, each unit noise component
``2 Phi(z_i) - 1``), so ``z ~ N(0, I)`` gives exactly the Monte Carlo's distribution.

Layout of ``z`` (:func:`input_dim` = ``6 n_samples + 30``): the unit noise, sample-major
(``z[6 k + j]`` is component ``j`` of sample ``k``), then the 8 vehicle, 5 gain,
8 disturbance, 6 start and 3 fan uniforms (:data:`UNIFORM_SIZES`).

A vehicle made of two vehicle keys' inputs (the pick-and-freeze rows of a Sobol' design,
:func:`mixed_inputs`) takes each *input column* from one key or the other: the
:data:`UNIFORM_COLUMNS` uniforms in the order above, then the ``piecewise`` key data
(:data:`PIECE_COLUMN`), then the whole unit-noise sequence (:data:`NOISE_COLUMN`);
:data:`INPUT_COLUMNS` in all.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial
from typing import Any

import jax
import jax.numpy as jnp
from jax.scipy.special import ndtr

from ..core.disturbances import noise_sequence, uniform_from_unit
from ..core.keys import stream
from .draws import UNIFORM_SIZES, VehicleUniforms, vehicle_uniforms

__all__ = [
    "UNIFORM_SIZES",
    "VehicleInputs",
    "input_dim",
    "inputs_from_normal",
    "UNIFORM_COLUMNS",
    "PIECE_COLUMN",
    "NOISE_COLUMN",
    "INPUT_COLUMNS",
    "uniform_columns",
    "key_inputs",
    "mixed_uniforms",
    "mixed_inputs",
]

#: uniforms of one vehicle's draws (the columns of :data:`UNIFORM_SIZES`, in order)
UNIFORM_COLUMNS = sum(n for _, n in UNIFORM_SIZES)
#: the input column of the ``piecewise`` disturbance's key data
PIECE_COLUMN = UNIFORM_COLUMNS
#: the input column of the whole unit-noise sequence
NOISE_COLUMN = UNIFORM_COLUMNS + 1
#: input columns of a vehicle (module docstring)
INPUT_COLUMNS = UNIFORM_COLUMNS + 2


def uniform_columns() -> dict[str, range]:
    """Uniform group name (a :class:`VehicleUniforms` field) -> its input columns."""
    out, k = {}, 0
    for name, size in UNIFORM_SIZES:
        out[name] = range(k, k + size)
        k += size
    return out


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class VehicleInputs:
    """One vehicle's random inputs (leading vehicle axis when batched): ``uniforms`` (its
    draws' uniforms in [0, 1)) and ``noise`` (n_samples, 6), the unit noise in [-1, 1]."""

    uniforms: VehicleUniforms
    noise: Any


def input_dim(n_samples: int) -> int:
    """Dimension of the standard-normal representation of a run of ``n_samples`` samples."""
    return 6 * int(n_samples) + sum(n for _, n in UNIFORM_SIZES)


@partial(jax.jit, static_argnames=("n_samples",))
def inputs_from_normal(z: Any, n_samples: int) -> VehicleInputs:
    """The inputs of standard-normal vectors ``z`` (n, :func:`input_dim`) (module docstring):
    uniforms ``Phi(z)``, unit noise ``2 Phi(z) - 1`` (with the arithmetic of
    ``jax.random.uniform``'s ``[-1, 1)`` draw); the ``piecewise`` key data are zero."""
    dtype = jnp.result_type(float)
    z = jnp.asarray(z, dtype)
    n = z.shape[0]
    if z.shape[1] != input_dim(n_samples):
        raise ValueError(f"z has {z.shape[1]} columns: allowed is input_dim({n_samples}) = {input_dim(n_samples)}")
    f = ndtr(z)
    k = 6 * int(n_samples)
    noise = uniform_from_unit(f[:, :k], -1.0, 1.0, dtype).reshape(n, n_samples, 6)
    groups = {}
    for name, size in UNIFORM_SIZES:
        groups[name] = f[:, k : k + size]
        k += size
    return VehicleInputs(uniforms=VehicleUniforms(**groups, piece_key=jnp.zeros((n, 2), jnp.uint32)), noise=noise)


def key_inputs(key: jax.Array, n_samples: int, dtype: Any) -> VehicleInputs:
    """The inputs vehicle key ``key`` (one vehicle) draws in the Monte Carlo: its draws' uniforms
    (:func:`~hovercraft_jax.mc.draws.vehicle_uniforms`) and the unit noise of its ``noise``
    stream at samples ``0 .. n_samples - 1``."""
    return VehicleInputs(
        uniforms=vehicle_uniforms(key, dtype), noise=noise_sequence(stream(key, "noise"), n_samples, dtype)
    )


def mixed_uniforms(a: VehicleUniforms, b: VehicleUniforms, from_b: Any) -> VehicleUniforms:
    """One vehicle's uniforms taken column by column from ``a`` or, where ``from_b``
    (:data:`INPUT_COLUMNS`,) bool is true, from ``b`` (the ``piecewise`` key data with
    :data:`PIECE_COLUMN`; :data:`NOISE_COLUMN` is not a uniform and is not read here)."""
    m = jnp.asarray(from_b, bool)
    cols = uniform_columns()
    groups = {
        name: jnp.where(m[cols[name].start : cols[name].stop], getattr(b, name), getattr(a, name)) for name in cols
    }
    return VehicleUniforms(**groups, piece_key=jnp.where(m[PIECE_COLUMN], b.piece_key, a.piece_key))


def mixed_inputs(key_a: jax.Array, key_b: jax.Array, from_b: Any, n_samples: int, dtype: Any) -> VehicleInputs:
    """The inputs of one vehicle made of two vehicle keys' (:func:`key_inputs`): every input
    column from ``key_a``'s except those with ``from_b`` (:data:`INPUT_COLUMNS`,) bool true,
    which are ``key_b``'s (the noise: the whole sequence of one key or the other)."""
    a, b = key_inputs(key_a, n_samples, dtype), key_inputs(key_b, n_samples, dtype)
    noise = jnp.where(jnp.asarray(from_b, bool)[NOISE_COLUMN], b.noise, a.noise)
    return VehicleInputs(uniforms=mixed_uniforms(a.uniforms, b.uniforms, from_b), noise=noise)
