"""Point simulations of the reduced loop (NumPy, vectorised over trajectories): the law on the
measured state, its hysteresis memory, and the project's RK4 map (:func:`~.reduced.rk4_map`, equal to
``core.simulate.step`` to 1e-12), with the noise and disturbance rotated into the reference's frame at
each sample's true phase.  They give the candidate set its states and the invariance check its
simulated exits; they decide nothing about soundness.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .commands import law_signals
from .reduced import ReducedCell, rk4_map

__all__ = ["Adversary", "hysteresis", "law_command", "rotated", "simulate_reduced", "one_step"]


@dataclass(frozen=True)
class Adversary:
    """How the noise and the disturbance are drawn at each sample: ``"random"`` (the Monte Carlo's:
    noise uniform in its box at every sample, the disturbance uniform in its box and constant per
    trajectory) or ``"vertex"`` (both at a random vertex of their boxes, redrawn every sample)."""

    kind: str = "random"


def hysteresis(s: np.ndarray, eps: float, held: np.ndarray) -> np.ndarray:
    """``sgn_eps(s)`` of (19)/(30) on NumPy floats, as ``core.controller.hysteresis_sign`` (tested
    equal): +1 above ``eps``, -1 below ``-eps``, the held sign between (0 held: the sign of ``s``)."""
    inside = np.where(held == 0, np.where(s >= 0, 1.0, -1.0), held)
    return np.where(s > eps, 1.0, np.where(s < -eps, -1.0, inside))


def rotated(angle: np.ndarray, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``R(-angle) (x, y)``: an inertial vector in the frame of the reference force."""
    c, s = np.cos(angle), np.sin(angle)
    return c * x + s * y, c * y - s * x


def law_command(
    rc: ReducedCell, z: np.ndarray, unit_noise: np.ndarray, angle: np.ndarray, held: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The command index of :data:`~.reduced.COMMANDS` and the new memory for reduced states ``z``
    (n, 4), unit noises (n, 6) in [-1, 1], the reference angles ``theta_r`` (n,) and held signs (n, 2)."""
    a = np.asarray(rc.noise) * unit_noise
    ex, ey = rotated(angle, a[:, 3] + rc.beta * a[:, 0], a[:, 4] + rc.beta * a[:, 1])
    meas = (z[:, 0] + ex, z[:, 1] + ey, z[:, 2] + a[:, 2], z[:, 3] + a[:, 5])
    s1, st = law_signals(rc, meas)
    sig1 = hysteresis(s1, rc.eps, held[:, 0])
    sig2 = hysteresis(st, rc.eps_theta, held[:, 1])
    su1, su2 = -sig1, -sig2  # (19), (30)
    cmd = np.where(su1 > 0, np.where(su2 > 0, 0, 1), np.where(su2 > 0, 2, 3))
    return cmd, np.stack([sig1, sig2], 1)


def one_step(rc: ReducedCell, z: np.ndarray, cmd: np.ndarray, delta_rot: np.ndarray) -> np.ndarray:
    """The RK4 map of states ``z`` (n, 4) under commands (n,) and disturbances (n, 3) held over the
    period (planar part in the frame at the sample)."""
    out = np.empty_like(z)
    for c in range(4):
        m = cmd == c
        if m.any():
            out[m] = np.stack(rk4_map(rc, tuple(z[m].T), c, tuple(delta_rot[m].T)), 1)
    return out


def _draw(rng: np.random.Generator, kind: str, shape: tuple[int, ...]) -> np.ndarray:
    if kind == "vertex":
        return rng.choice([-1.0, 1.0], shape)
    return rng.uniform(-1.0, 1.0, shape)


def simulate_reduced(
    rc: ReducedCell, z0: np.ndarray, n_steps: int, *, rng: np.random.Generator, adversary: Adversary, keep_from: int
) -> np.ndarray:
    """Trajectories from ``z0`` (n, 4) with zero memory at phase 0; the states at samples
    ``keep_from .. n_steps - 1``, shape (n_steps - keep_from, n, 4)."""
    n = z0.shape[0]
    z = z0.copy()
    held = np.zeros((n, 2))
    level = np.asarray(rc.disturbance)
    const = _draw(rng, "random", (n, 3)) * level
    kept = []
    for k in range(n_steps):
        angle = np.full(n, rc.w * rc.Ts * k)
        cmd, held = law_command(rc, z, _draw(rng, adversary.kind, (n, 6)), angle, held)
        d = const if adversary.kind == "random" else _draw(rng, "vertex", (n, 3)) * level
        if rc.bound == "disk":  # the planar part into the disk of radius level_x
            norm = np.maximum(np.hypot(d[:, 0], d[:, 1]) / level[0], 1.0)
            d = np.concatenate([d[:, :2] / norm[:, None], d[:, 2:]], 1)
        dx, dy = rotated(angle, d[:, 0], d[:, 1])
        if k >= keep_from:
            kept.append(z.copy())
        z = one_step(rc, z, cmd, np.stack([dx, dy, d[:, 2]], 1))
    return np.stack(kept)
