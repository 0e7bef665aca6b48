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
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial
from typing import Any

import jax
import jax.numpy as jnp
from jax.scipy.special import ndtr

from ..core.disturbances import uniform_from_unit
from .draws import UNIFORM_SIZES, VehicleUniforms

__all__ = [
    "UNIFORM_SIZES",
    "VehicleInputs",
    "input_dim",
    "inputs_from_normal",
]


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
