"""The search space of the worst-case search: a vector ``z`` in R^D and the admissible
``parametric`` disturbance it stands for (:mod:`hovercraft_jax.core.disturbances`).

No constraint on ``z``: admissibility is built into the model (K piecewise-constant values
per component, a constant and M sinusoids; the total is clipped so that
``|delta_i(t)| <= level_i`` at every t, or the planar part kept in the disk of the planar
level with ``bound = "disk"``).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from ...core.checks import Choice, Interval, param, validate_fields
from ...core.disturbances import Disturbance, disturbance_fn, parametric_disturbance
from ...core.params import NONNEGATIVE, POSITIVE

__all__ = [
    "SearchSpace",
    "NoiseSpace",
    "JointSpace",
    "decode_joint",
    "constant_params",
    "bias_params",
    "frequency_error",
]


def frequency_error(f_min: float, f_max: float) -> str | None:
    """What is allowed for ``f_max`` given ``f_min`` [Hz] (``None``: the pair is allowed)."""
    return None if f_max >= f_min else f"a number >= f_min = {f_min!r}"


@dataclass(frozen=True)
class SearchSpace:
    """Layout of a search vector ``z`` (length :attr:`dim`):
    ``pieces (3K) | value (3) | amp (3M) | freq (3M) | phase (3M)``.

    pieces, value, amp are used raw (the model clips the sum to [-1, 1]); freq =
    f_min + (f_max - f_min) sigmoid(z) [Hz]; phase = pi z [rad].  The K pieces split
    ``span`` seconds (the run's duration) evenly.
    """

    pieces: int = param(16, Interval(1, low_open=False, integer=True), doc="piecewise-constant intervals K")
    sinusoids: int = param(2, Interval(0, low_open=False, integer=True), doc="sinusoids M per component")
    span: float = param(80.0, POSITIVE, doc="time split by the pieces [s]")
    f_min: float = param(0.0, NONNEGATIVE, doc="lowest sinusoid frequency [Hz]")
    f_max: float = param(0.5, NONNEGATIVE, doc="highest sinusoid frequency [Hz]")
    bound: str = param(
        "disk",
        Choice(("box", "disk")),
        doc="admissible set of the planar part: 'box' (|delta_i| <= level_i) or 'disk' (planar norm)",
    )

    def __post_init__(self) -> None:
        validate_fields(self, "SearchSpace")
        msg = frequency_error(self.f_min, self.f_max)
        if msg is not None:
            raise ValueError(f"SearchSpace.f_max = {self.f_max!r}: allowed is {msg}")

    @property
    def dim(self) -> int:
        """Length D of a search vector."""
        return 3 * self.pieces + 3 + 9 * self.sinusoids

    def decode(self, z: Any, level: Any) -> Disturbance:
        """The ``parametric`` disturbances of a batch ``z`` (P, D) for level (3,) (batched on axis 0)."""
        return _decode(z, level, 3, self.pieces, self.sinusoids, self.f_min, self.f_max, self.span, self.bound)


def _decode(z: Any, level: Any, C: int, K: int, M: int, f_min: float, f_max: float, span: float, bound: str) -> Any:
    """The ``parametric`` signals of ``C`` components of a batch ``z`` (P, D): the layout
    ``pieces (CK) | value (C) | amp (CM) | freq (CM) | phase (CM)``."""
    z = jnp.asarray(z)
    dtype = z.dtype
    P = z.shape[0]
    o = 0
    pieces = z[:, o : o + C * K].reshape(P, C, K)
    o += C * K
    value = z[:, o : o + C]
    o += C
    amp = z[:, o : o + C * M].reshape(P, C, M)
    o += C * M
    freq = f_min + (f_max - f_min) * jax.nn.sigmoid(z[:, o : o + C * M].reshape(P, C, M))
    o += C * M
    phase = jnp.pi * z[:, o : o + C * M].reshape(P, C, M)
    lv = jnp.broadcast_to(jnp.asarray(level, dtype), (P, C))
    return parametric_disturbance(
        lv,
        pieces=pieces,
        value=value,
        amp=amp,
        freq=freq,
        phase=phase,
        hold=jnp.full((P,), span / K, dtype),
        bound=bound,
        dtype=dtype,
    )


@dataclass(frozen=True)
class NoiseSpace:
    """Layout of the noise part of a search vector (length :attr:`dim`), the disturbance's
    design on the six state components: ``pieces (6K) | bias (6) | amp (6M) | freq (6M) |
    phase (6M)``; the unit noise at sample ``k`` (time ``t_k = k Ts``) is
    ``u_i(t_k) = clip(pieces_i[j(t_k)] + bias_i + sum_m amp_im sin(2 pi freq_im t_k + phase_im), -1, 1)``
    (the ``parametric`` model of :mod:`hovercraft_jax.core.disturbances` with level 1 and the
    box bound), so ``|nu_i| <= amplitude_i`` at every sample whatever the parameters.
    """

    pieces: int = param(16, Interval(1, low_open=False, integer=True), doc="piecewise-constant intervals K")
    sinusoids: int = param(2, Interval(0, low_open=False, integer=True), doc="sinusoids M per component")
    span: float = param(80.0, POSITIVE, doc="time split by the pieces [s]")
    f_min: float = param(0.0, NONNEGATIVE, doc="lowest sinusoid frequency [Hz]")
    f_max: float = param(12.5, NONNEGATIVE, doc="highest sinusoid frequency [Hz]")

    def __post_init__(self) -> None:
        validate_fields(self, "NoiseSpace")
        msg = frequency_error(self.f_min, self.f_max)
        if msg is not None:
            raise ValueError(f"NoiseSpace.f_max = {self.f_max!r}: allowed is {msg}")

    @property
    def dim(self) -> int:
        """Length of the noise part of a search vector."""
        return 6 * (self.pieces + 1 + 3 * self.sinusoids)

    def decode(self, z: Any, n_samples: int, Ts: float) -> jax.Array:
        """The unit noise sequences (P, n_samples, 6) of a batch ``z`` (P, dim), each in [-1, 1]."""
        z = jnp.asarray(z)
        one = jnp.ones((6,), z.dtype)
        sig = _decode(z, one, 6, self.pieces, self.sinusoids, self.f_min, self.f_max, self.span, "box")
        t = jnp.arange(n_samples, dtype=z.dtype) * jnp.asarray(Ts, z.dtype)
        return jax.vmap(lambda d: jax.vmap(lambda tk: disturbance_fn(d, tk)(tk))(t))(sig)


@dataclass(frozen=True)
class JointSpace:
    """A search vector ``z = (disturbance part | noise part)``; ``noise`` ``None``: the
    disturbance alone is searched (the noise comes from the vehicle's key)."""

    dist: SearchSpace
    noise: NoiseSpace | None = None

    @property
    def dim(self) -> int:
        """Length D of a search vector."""
        return self.dist.dim + (0 if self.noise is None else self.noise.dim)

    def decode(self, z: Any, level: Any, n_samples: int, Ts: float) -> tuple[Disturbance, jax.Array | None]:
        """The disturbances and unit noise sequences (P, n_samples, 6) (``None``: not searched) of ``z`` (P, D)."""
        z = jnp.asarray(z)
        dist = self.dist.decode(z[:, : self.dist.dim], level)
        if self.noise is None:
            return dist, None
        return dist, self.noise.decode(z[:, self.dist.dim :], n_samples, Ts)

    def bounded(self) -> np.ndarray:
        """Which entries of z are amplitudes (pieces, constant, sinusoid amplitudes) rather than
        frequencies or phases (D,) bool: the projection of the gradient search clips these to [-1, 1]."""
        parts = [(3, self.dist.pieces, self.dist.sinusoids)]
        if self.noise is not None:
            parts.append((6, self.noise.pieces, self.noise.sinusoids))
        return np.concatenate([np.r_[np.ones(C * (K + 1 + M), bool), np.zeros(2 * C * M, bool)] for C, K, M in parts])


@partial(jax.jit, static_argnames=("space", "n_samples"))
def _decode_compiled(space: JointSpace, z: Any, level: Any, n_samples: int, Ts: Any) -> Any:
    return space.decode(z, level, n_samples, Ts)


def decode_joint(
    space: JointSpace, z: Any, level: Any, n_samples: int, Ts: Any
) -> tuple[Disturbance, jax.Array | None]:
    """:meth:`JointSpace.decode` as the search uses it (the one decoding of the search, its
    traces and its stored realisations): compiled where the noise is searched (a noise sequence
    per member), op by op where it is not (as the disturbance-only search always decoded, so
    its results stay bit for bit)."""
    if space.noise is None:
        return space.decode(z, level, n_samples, Ts)
    return _decode_compiled(space, z, level, n_samples, Ts)


def constant_params(space: SearchSpace, unit: Any) -> np.ndarray:
    """Search vectors of constant disturbances ``level * unit`` (unit (P, 3), |unit_i| <= 1)."""
    unit = np.asarray(unit, float)
    z = np.zeros((unit.shape[0], space.dim))
    z[:, 3 * space.pieces : 3 * space.pieces + 3] = unit
    return z


def bias_params(space: JointSpace, dist_unit: Any, bias: Any) -> np.ndarray:
    """Search vectors of constant disturbances ``level * dist_unit`` (P, 3) with a constant
    measurement bias ``amplitude * bias`` (P, 6) (``|bias_i| <= 1``; needs ``space.noise``)."""
    assert space.noise is not None
    dist_unit = np.asarray(dist_unit, float)
    z = np.zeros((dist_unit.shape[0], space.dim))
    z[:, : space.dist.dim] = constant_params(space.dist, dist_unit)
    o = space.dist.dim + 6 * space.noise.pieces
    z[:, o : o + 6] = np.asarray(bias, float)
    return z
