"""The search space of the worst-case search: a vector ``z`` in R^D and the admissible
``parametric`` disturbance it stands for (:mod:`hovercraft_jax.core.disturbances`).

No constraint on ``z``: admissibility is built into the model (K piecewise-constant values
per component, a constant and M sinusoids; the total is clipped so that
``|delta_i(t)| <= level_i`` at every t, or the planar part kept in the disk of the planar
level with ``bound = "disk"``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from ...core.checks import Choice, Interval, param, validate_fields
from ...core.disturbances import Disturbance, parametric_disturbance
from ...core.params import NONNEGATIVE, POSITIVE

__all__ = ["SearchSpace", "constant_params", "frequency_error"]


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
        z = jnp.asarray(z)
        dtype = z.dtype
        P = z.shape[0]
        K, M = self.pieces, self.sinusoids
        o = 0
        pieces = z[:, o : o + 3 * K].reshape(P, 3, K)
        o += 3 * K
        value = z[:, o : o + 3]
        o += 3
        amp = z[:, o : o + 3 * M].reshape(P, 3, M)
        o += 3 * M
        freq = self.f_min + (self.f_max - self.f_min) * jax.nn.sigmoid(z[:, o : o + 3 * M].reshape(P, 3, M))
        o += 3 * M
        phase = jnp.pi * z[:, o : o + 3 * M].reshape(P, 3, M)
        lv = jnp.broadcast_to(jnp.asarray(level, dtype), (P, 3))
        return parametric_disturbance(
            lv,
            pieces=pieces,
            value=value,
            amp=amp,
            freq=freq,
            phase=phase,
            hold=jnp.full((P,), self.span / K, dtype),
            bound=self.bound,
            dtype=dtype,
        )


def constant_params(space: SearchSpace, unit: Any) -> np.ndarray:
    """Search vectors of constant disturbances ``level * unit`` (unit (P, 3), |unit_i| <= 1)."""
    unit = np.asarray(unit, float)
    z = np.zeros((unit.shape[0], space.dim))
    z[:, 3 * space.pieces : 3 * space.pieces + 3] = unit
    return z
