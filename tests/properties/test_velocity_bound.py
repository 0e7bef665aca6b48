"""Property 1 (Lemma 1): under any admissible fan sequence the velocities stay bounded.

Bound used, derived from (4)-(6).  Let the held fan forces (Fs, Fp) range over an
action set ``A`` and let ``U1 = max_A |u1| = max_A |Fs + Fp| / m`` and
``U2 = max_A |u2| = max_A |Fs - Fp| l / J``:

* Table 2 (one fan at a time): ``U1 = max(F_fwd, F_rev) / m``, ``U2 = max(F_fwd, F_rev) l / J``;
* all nine combinations ``Fs, Fp in {-F_rev, 0, F_fwd}``: both fans pushing give
  ``U1 = 2 max(F_fwd, F_rev) / m``, opposite fans ``U2 = (F_fwd + F_rev) l / J``.

With ``|delta_i(t)| <= dbar_i``, (4) gives ``d|vx|/dt <= -beta |vx| + U1 |cos theta| + dbar_x
<= -beta |vx| + U1 + dbar_x``, so by comparison ``|vx(t)| <= max(|vx(0)|, (U1 + dbar_x) / beta)``
(the sharper per-component value ``(U1 |cos| + dbar)/beta`` is not used: theta is
not held).  Likewise ``|vy(t)| <= max(|vy(0)|, (U1 + dbar_y) / beta)``, for the planar
speed (``d||v||/dt <= -beta ||v|| + U1 + ||dbar_xy||``)
``||v(t)|| <= max(||v(0)||, (U1 + ||dbar_xy||) / beta)``, and from (6)
``|omega(t)| <= max(|omega(0)|, (U2 + dbar_theta) / gamma)``.

The test integrates (1)-(6) with :func:`hovercraft_jax.core.plant.integrate` (the
simulator's integrator) and, independently, with ``substeps`` calls of
:func:`hovercraft_jax.core.plant.rk4_step` on :func:`hovercraft_jax.core.plant.dynamics`, inputs
held over each period of ``Ts``, and checks every period end.  Tolerance: RK4 is not
exact, but for these linear velocity equations with |omega h| <= 0.6 its error is
orders of magnitude below ``RTOL = 1e-6`` of the bound.  The two integrations must also
agree with each other (``AGREE`` = 1e-9 relative): the simulator's integrator is RK4
of (1)-(6), whatever its internal organisation.

Fan sequences are random actions (a fresh one every ``hold`` periods, ``hold`` from
1 to the whole run, so that both fast switching and saturating held pushes occur);
disturbances ``dbar_i clip(a_i + b_i sin(2 pi f_i t + phi_i), -1, 1)`` include the
constant extremes ``+-dbar_i``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import partial

import hypothesis.strategies as st
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, note, settings

from hovercraft_jax import VehicleParams
from hovercraft_jax.core.plant import dynamics, integrate, normalised_inputs, rk4_step, table2

from .strategies import unit, vehicles
from .support import BATCH_HEALTH, stack_trees

#: a hypothesis suite: in the whole run (CI), not the edit loop (`-m "not slow"`)
pytestmark = pytest.mark.slow

N_DRAWN = 8  # cases drawn per example, each run with every hold of HOLDS
P = 400  # periods per run
HOLDS = (1, 10, 50, P)
N = N_DRAWN * len(HOLDS)  # runs per example
SUBSTEPS = 4
RTOL = 1e-6
AGREE = 1e-9  # integrate vs rk4_step o dynamics, relative to (1 + |X|)


@dataclass(frozen=True)
class BoundCase:
    """One open-loop run (pasteable repr).  actions: ``"table2"`` or ``"nine"``; a fresh
    random action (from ``jax.random.key(seed)``) every ``hold`` periods of ``Ts``;
    disturbance ``delta_i(t) = dbar_i clip(a_i + b_i sin(2 pi f_i t + phi_i), -1, 1)``."""

    vehicle: VehicleParams
    X0: tuple
    Ts: float
    actions: str
    hold: int
    seed: int
    dbar: tuple
    a: tuple
    b: tuple
    f: tuple
    phi: tuple


def action_bounds(vehicle: VehicleParams, actions: str) -> tuple[float, float]:
    """``(U1, U2) = (max |u1|, max |u2|)`` over the action set (module docstring)."""
    Fmax = max(vehicle.F_fwd, vehicle.F_rev)
    if actions == "table2":
        return Fmax / vehicle.m, Fmax * vehicle.l / vehicle.J
    return 2 * Fmax / vehicle.m, (vehicle.F_fwd + vehicle.F_rev) * vehicle.l / vehicle.J


def velocity_bounds(c: BoundCase) -> dict[str, float]:
    veh = c.vehicle
    U1, U2 = action_bounds(veh, c.actions)
    beta, gamma = veh.b_lin / veh.m, veh.b_rot / veh.J
    v0 = c.X0[3:6]
    return {
        "vx": max(abs(v0[0]), (U1 + c.dbar[0]) / beta),
        "vy": max(abs(v0[1]), (U1 + c.dbar[1]) / beta),
        "speed": max(math.hypot(v0[0], v0[1]), (U1 + math.hypot(c.dbar[0], c.dbar[1])) / beta),
        "omega": max(abs(v0[2]), (U2 + c.dbar[2]) / gamma),
    }


@st.composite
def bound_cases(draw) -> BoundCase:
    X0 = (
        draw(unit(-5, 5)),
        draw(unit(-5, 5)),
        draw(unit(-math.pi, math.pi)),
        draw(unit(-3, 3)),
        draw(unit(-3, 3)),
        draw(unit(-20, 20)),
    )
    tri = lambda s: st.tuples(s, s, s)  # noqa: E731
    return BoundCase(
        vehicle=draw(vehicles(spread=0.5)),
        X0=X0,
        Ts=draw(unit(0.01, 0.1)),
        actions=draw(st.sampled_from(["table2", "nine"])),
        hold=1,
        seed=draw(st.integers(0, 2**31 - 1)),
        dbar=draw(tri(unit(0.0, 0.5))),
        a=draw(tri(unit(-1.0, 1.0))),
        b=draw(tri(unit(-1.0, 1.0))),
        f=draw(tri(unit(0.0, 2.0))),
        phi=draw(tri(unit(-math.pi, math.pi))),
    )


def _forces(idx, nine, vehicle):
    """Held fan forces of action ``idx``: Table 2 via the package's ``table2`` (signs of u1
    and u2 from the two bits of idx in 0..3), or the nine combinations ``idx = 3 i + j``
    of ``{-F_rev, 0, F_fwd}``."""
    s1 = jnp.where(idx // 2 == 0, 1.0, -1.0)
    s2 = jnp.where(idx % 2 == 0, 1.0, -1.0)
    Fs2, Fp2 = table2(s1, s2, vehicle)
    levels = jnp.stack([-vehicle.F_rev, jnp.zeros_like(vehicle.F_rev), vehicle.F_fwd])
    Fs9, Fp9 = levels[idx // 3], levels[idx % 3]
    return jnp.where(nine, Fs9, Fs2), jnp.where(nine, Fp9, Fp2)


@partial(jax.jit, static_argnames=("n_periods", "substeps"))
def open_loop(X0, vehicle, Ts, nine, hold, seed, dbar, a, b, f, phi, *, n_periods, substeps):
    """States at the end of every period of one run, by ``integrate`` and by ``rk4_step``."""
    key = jax.random.key(seed)
    idx_all = jax.random.randint(key, (n_periods,), 0, jnp.where(nine, 9, 4))
    two_pi = 2 * jnp.pi

    def delta_fn(t):
        return dbar * jnp.clip(a + b * jnp.sin(two_pi * f * t + phi), -1.0, 1.0)

    def body(carry, k):
        X_int, X_rk = carry
        idx = idx_all[(k // hold) * hold]
        Fs, Fp = _forces(idx, nine, vehicle)
        u1, u2 = normalised_inputs(Fs, Fp, vehicle)
        t0 = k.astype(Ts.dtype) * Ts
        X_int = integrate(X_int, u1, u2, delta_fn, vehicle, t0, Ts, substeps)
        h = Ts / substeps
        rhs = lambda t, x: dynamics(x, u1, u2, delta_fn(t), vehicle)  # noqa: E731
        for i in range(substeps):
            X_rk = rk4_step(rhs, t0 + i * h, X_rk, h)
        return (X_int, X_rk), (X_int, X_rk)

    _, (Xi, Xr) = jax.lax.scan(body, (X0, X0), jnp.arange(n_periods))
    return Xi, Xr


_open_loop_batch = jax.jit(
    jax.vmap(partial(open_loop, n_periods=P, substeps=SUBSTEPS)),
)


def _run(cases):
    arr = lambda name: np.asarray([getattr(c, name) for c in cases], np.float64)  # noqa: E731
    Xi, Xr = _open_loop_batch(
        arr("X0"),
        stack_trees([c.vehicle for c in cases]),
        arr("Ts"),
        np.asarray([c.actions == "nine" for c in cases]),
        np.asarray([c.hold for c in cases], np.int64),
        np.asarray([c.seed for c in cases], np.int64),
        arr("dbar"),
        arr("a"),
        arr("b"),
        arr("f"),
        arr("phi"),
    )
    return np.asarray(Xi), np.asarray(Xr)


@settings(max_examples=25, suppress_health_check=BATCH_HEALTH)
@given(st.lists(bound_cases(), min_size=N_DRAWN, max_size=N_DRAWN))
def test_velocities_stay_within_lemma1_bound(drawn):
    # each drawn case with every hold (a fresh action each period ... one action for the whole run)
    cases = [dataclasses.replace(c, hold=h, seed=(c.seed + j) % 2**31) for c in drawn for j, h in enumerate(HOLDS)]
    Xi, Xr = _run(cases)
    for i, c in enumerate(cases):
        bnd = velocity_bounds(c)
        gap = np.abs(Xi[i] - Xr[i]) / (1.0 + np.abs(Xr[i]))
        if not gap.max() <= AGREE:
            note(f"failing case (run {i} of {len(cases)}): {c!r}")
            note(
                f"integrate and rk4_step(dynamics) disagree: max relative gap {gap.max():.3e} per component "
                f"{gap.max(axis=0)}"
            )
        assert gap.max() <= AGREE, "model.integrate is not RK4 of model.dynamics"
        for name, X in (("integrate", Xi[i]), ("rk4_step", Xr[i])):
            got = {
                "vx": np.abs(X[:, 3]).max(),
                "vy": np.abs(X[:, 4]).max(),
                "speed": np.hypot(X[:, 3], X[:, 4]).max(),
                "omega": np.abs(X[:, 5]).max(),
            }
            bad = {k: (float(got[k]), bnd[k]) for k in bnd if not got[k] <= bnd[k] * (1 + RTOL)}
            if bad:
                note(f"failing case (run {i} of {len(cases)}, integrator {name}): {c!r}")
                note(
                    f"(max reached, bound) per component: {bad}; rebuild: "
                    f"test_velocity_bound._run([case] * {N}) (jit is compiled for {N} runs of {P} periods)"
                )
            assert not bad, f"{name}: velocity bound exceeded: {bad}"
