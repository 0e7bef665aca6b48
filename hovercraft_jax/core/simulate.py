"""Sampled-data closed loop (MODEL.md §5): one vehicle's step, scan, vmap, jit.

At each control sample ``k`` (time ``t_k = k Ts``) the step

1. measures ``X-hat = X + nu_k``, ``nu_k = amplitude * u_k`` with the unit noise ``u_k``
   drawn from ``fold_in(key, k)`` or, where the caller gives it, taken as an input (the
   one door for logged, searched and MCMC-moved noise; the key's own sequence,
   :func:`~hovercraft_jax.core.disturbances.noise_sequence`, gives bit for bit the key path),
2. estimates the velocity (measured state, or finite differences),
3. evaluates the flat reference (8)-(9) on the controller's *model* of the vehicle
   and the control law ``run.controller`` (:mod:`~hovercraft_jax.core.control_law`: the
   paper's cascade (11)-(30), a baseline or a plugin), updating its memory,
4. picks the fans from Table 2 and integrates the true plant (1)-(6) over one
   zero-order-hold period with ``substeps`` RK4 steps.

The scan runs over the sample index (unbatched), with the vmap over vehicles inside,
so everything that does not depend on a vehicle (the reference and its flat map)
is computed once per sample for the whole batch.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from . import threefry
from .control_law import Measurement, commands_allowed, has_smoothed, law_of, switch_signals
from .controller import velocity_estimate
from .disturbances import Disturbance, disturbance_fn, disturbance_settings, draw_disturbance, unit_noise
from .keys import stream, vehicle_key
from .params import NONNEGATIVE, Gains, RunSettings, VehicleParams
from .plant import (
    Actuator,
    fan_forces,
    integrate_inputs,
    lagged_force,
    normalised_inputs,
)
from .reference import as_trajectory, flat_reference, wrap

__all__ = [
    "Scenario",
    "SimState",
    "StepOutput",
    "initial_state",
    "step",
    "rollout",
    "simulate_batch",
    "scenario_axes",
    "broadcast_tree",
    "single_run",
]


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Scenario:
    """Everything one vehicle's run depends on, except its key and initial state.

    vehicle: the true plant; model: the controller's (nominal) vehicle model, used
    for the flat map and (17); gains: the gains of the law ``run.controller``
    (:class:`~.params.Gains` for the built-in laws, a plugin's own ``gains_type``);
    reference: a trajectory pytree ``t -> p_r``;
    run: sampling settings; noise: (6,) amplitudes of ``nu`` [m, m, rad, m/s, m/s, rad/s];
    disturbance: this vehicle's disturbance realisation; actuator: fan lag, thrust
    error and command delay (``None``: ideal fans).
    """

    vehicle: VehicleParams
    model: VehicleParams
    gains: Gains
    reference: Any
    run: RunSettings
    noise: Any
    disturbance: Disturbance
    actuator: Actuator | None = None


def scenario_axes(
    *,
    vehicle: Any = 0,
    model: Any = None,
    gains: Any = 0,
    reference: Any = None,
    run: Any = None,
    noise: Any = None,
    disturbance: Any = 0,
    actuator: Any = 0,
) -> Scenario:
    """A ``vmap`` ``in_axes`` prefix for :class:`Scenario` (0 = per vehicle, None = shared)."""
    return Scenario(
        vehicle=vehicle,
        model=model,
        gains=gains,
        reference=reference,
        run=run,
        noise=noise,
        disturbance=disturbance,
        actuator=actuator,
    )


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class SimState:
    """Carried per-vehicle state: true plant state X (6,), the law's memory (the paper law's:
    the held signs of (19) and (30), ``0`` before the first decision), the previous measured
    pose (3,) for finite-difference velocities, the fan command waiting out a command
    delay (2,), the fans' actual forces (2,) [N] (for the fan lag) and the previous sample's
    switch signals (2,) (:func:`~.control_law.switch_signals`)."""

    X: jax.Array
    memory: Any
    prev_pose: jax.Array
    pending: jax.Array
    force: jax.Array
    signs: jax.Array


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class StepOutput:
    """What one sample produces: the state and reference *at* ``t_k`` and the command
    applied over ``[t_k, t_k + Ts)``; ``sign_u1``, ``sign_u2``: the law's switch signals;
    ``theta_d``, ``theta_err``: its desired heading and heading error (without them in its
    signals: theta_r and theta - theta_r); ``cmd_ok``: whether both commands were in the law's
    declared set."""

    t: jax.Array
    X: jax.Array
    p_ref: jax.Array
    theta_r: jax.Array
    theta_d: jax.Array
    theta_err: jax.Array
    Fs: jax.Array
    Fp: jax.Array
    sign_u1: jax.Array
    sign_u2: jax.Array
    cmd_ok: jax.Array


def initial_state(X0: Any, dtype: Any = None, controller: str = "paper") -> SimState:
    """Start state from ``X0 = (x, y, theta, vx, vy, omega)`` for the law named ``controller``
    (:func:`~.control_law.law_of`): its initial memory (the paper's: no hysteresis decision yet)."""
    X0 = jnp.asarray(X0, dtype or jnp.result_type(float))
    return SimState(
        X=X0,
        memory=law_of(controller).init_memory(X0.dtype),
        prev_pose=X0[:3],
        pending=jnp.zeros((2,), X0.dtype),
        force=jnp.zeros((2,), X0.dtype),
        signs=jnp.zeros((2,), X0.dtype),
    )


def step(
    key: jax.Array, state: SimState, k: Any, sc: Scenario, noise: jax.Array | None = None, *, width: Any = None
) -> tuple[SimState, StepOutput]:
    """One control sample of one vehicle (see module docstring). ``key`` is the
    vehicle's noise key; ``k`` the sample index; ``noise``: this sample's unit noise (6,),
    each component in [-1, 1] for an admissible realisation (``None``: drawn from the key).
    ``width`` (``None``: the true loop): the smoothed surrogate of the worst-case search's
    gradients, the law's ``smooth_control`` (the paper's: every hysteresis sign a ``tanh`` of
    that width, :func:`~hovercraft_jax.core.controller.smooth_hysteresis_sign`, and Table 2 its
    interpolation, :func:`~hovercraft_jax.core.plant.smooth_fan_commands`); ``width -> 0``
    recovers the true loop; a law without one raises ``ValueError``."""
    dtype = state.X.dtype
    Ts = jnp.asarray(sc.run.Ts, dtype)
    t = jnp.asarray(k, dtype) * Ts
    u = unit_noise(threefry.fold_in(key, k), dtype) if noise is None else jnp.asarray(noise, dtype)
    meas = state.X + jnp.asarray(sc.noise, dtype) * u  # X-hat = X + nu
    prev = jnp.where(k == 0, meas[:3], state.prev_pose)
    vel = velocity_estimate(meas, prev, Ts, sc.run.velocity)
    ref = flat_reference(sc.reference, t, sc.model, sc.run.family)
    law = law_of(sc.run.controller)
    m = Measurement(pose=meas[:3], vel=vel, t=t, Ts=Ts)
    if width is None:
        cmd, memory, signals = law.control(m, ref, sc.gains, sc.model, state.memory)
    elif has_smoothed(law):
        cmd, memory, signals = law.smooth_control(m, ref, sc.gains, sc.model, state.memory, width)
    else:
        raise ValueError(
            f"step(width=...): controller {sc.run.controller!r} gives no smoothed variant (smooth_control); "
            "allowed is a law that has one"
        )
    cmd = jnp.asarray(cmd).astype(dtype)
    theta_d = jnp.asarray(signals["theta_d"], dtype) if "theta_d" in signals else ref.theta_r
    theta_err = jnp.asarray(signals["theta_err"], dtype) if "theta_err" in signals else wrap(meas[2] - theta_d)
    signs = switch_signals(signals, cmd)
    act = sc.actuator
    applied = state.pending if (act is not None and act.delay) else cmd
    Fs, Fp = fan_forces(applied[0], applied[1], sc.vehicle)
    if act is not None:
        Fs, Fp = Fs * act.gain_s, Fp * act.gain_p
    F_cmd = jnp.stack([Fs, Fp])
    dist_fn = disturbance_fn(sc.disturbance, t, k)
    if act is not None and act.lag:
        # each fan: F' = (F_cmd - F)/tau, solved exactly over the hold period
        F0 = state.force
        tau = jnp.asarray(act.tau, dtype)

        def u_fn(tt: Any) -> tuple[jax.Array, jax.Array]:
            F = lagged_force(F_cmd, F0, tau, tt - t)
            return normalised_inputs(F[0], F[1], sc.vehicle)

        force = lagged_force(F_cmd, F0, tau, Ts)
    else:
        u1, u2 = normalised_inputs(Fs, Fp, sc.vehicle)

        def u_fn(tt: Any) -> tuple[jax.Array, jax.Array]:
            return u1, u2

        force = F_cmd
    X_next = integrate_inputs(state.X, u_fn, dist_fn, sc.vehicle, t, Ts, sc.run.substeps)
    new = SimState(X=X_next, memory=memory, prev_pose=meas[:3], pending=cmd, force=force, signs=signs)
    rec = StepOutput(
        t=t,
        X=state.X,
        p_ref=ref.p,
        theta_r=ref.theta_r,
        theta_d=theta_d,
        theta_err=theta_err,
        Fs=Fs,
        Fp=Fp,
        sign_u1=signs[0],
        sign_u2=signs[1],
        cmd_ok=jnp.all(commands_allowed(law, cmd)),
    )
    return new, rec


def rollout(
    keys: jax.Array,
    states: SimState,
    sc: Scenario,
    n_samples: int,
    axes: Scenario,
    noise: jax.Array | None = None,
) -> tuple[SimState, StepOutput]:
    """Scan ``n_samples`` samples of a batch of vehicles; returns the final states and the
    stacked per-sample outputs (leading axes: sample, vehicle).  ``noise``: the unit noise
    (n_samples, vehicles, 6) as an input (``None``: drawn from ``keys``)."""
    if noise is None:
        batched = jax.vmap(step, in_axes=(0, 0, None, axes))

        def body(carry: SimState, k: jax.Array) -> tuple[SimState, StepOutput]:
            return batched(keys, carry, k, sc)

        return jax.lax.scan(body, states, jnp.arange(n_samples))
    given = jax.vmap(step, in_axes=(0, 0, None, axes, 0))

    def body_given(carry: SimState, xs: tuple[jax.Array, jax.Array]) -> tuple[SimState, StepOutput]:
        return given(keys, carry, xs[0], sc, xs[1])

    return jax.lax.scan(body_given, states, (jnp.arange(n_samples), noise))


@partial(jax.jit, static_argnames=("n_samples", "axes"))
def _simulate_batch(
    keys: jax.Array, X0: jax.Array, sc: Scenario, n_samples: int, axes: Any, noise: jax.Array | None = None
) -> StepOutput:
    states = jax.vmap(lambda x: initial_state(x, controller=sc.run.controller))(X0)
    seq = None if noise is None else jnp.swapaxes(noise, 0, 1)
    _, rec = rollout(keys, states, sc, n_samples, axes.tree, seq)
    return jax.tree.map(lambda a: jnp.swapaxes(a, 0, 1), rec)


def simulate_batch(
    keys: jax.Array,
    X0: Any,
    sc: Scenario,
    *,
    n_samples: int | None = None,
    axes: Scenario | None = None,
    noise: Any = None,
) -> StepOutput:
    """Full trajectories for a few vehicles (for plots and tests).

    keys: (N,) typed keys or (N, 2) raw keys, one per vehicle; X0: (N, 6) initial
    states; ``sc`` with per-vehicle fields batched as ``axes`` says (default: vehicle,
    gains and disturbance batched on axis 0, the rest shared); noise: the unit
    measurement noise (N, n_samples, 6) as an input, ``nu = sc.noise * noise`` (``None``:
    drawn from ``keys``, the Monte Carlo's stream).  Returns a :class:`StepOutput` with
    leading axes (vehicle, sample).
    """
    n = sc.run.n_samples() if n_samples is None else int(n_samples)
    axes = scenario_axes() if axes is None else axes
    dtype = jnp.result_type(float)
    X0 = jnp.asarray(X0, dtype)
    if noise is not None:
        noise = jnp.asarray(noise, dtype)
        if noise.shape != (X0.shape[0], n, 6):
            want = (X0.shape[0], n, 6)
            raise ValueError(f"noise has shape {noise.shape}: allowed is (vehicles, samples, 6) = {want}")
    if X0.shape[0] == 1:
        # XLA compiles a batch of one differently (the degenerate axis changes fusion and
        # multiply-add contraction); run it as a batch of two so a vehicle alone gives
        # bit for bit what it gives in any batch
        twice = lambda tree: jax.tree.map(lambda a: jnp.concatenate([a, a]), tree)  # noqa: E731
        sc2 = jax.tree.map(lambda ax, sub: twice(sub) if ax == 0 else sub, axes, sc, is_leaf=lambda x: x is None)
        out = _simulate_batch(twice(keys), twice(X0), sc2, n, _Hashable(axes), None if noise is None else twice(noise))
        return jax.tree.map(lambda a: a[:1], out)
    return _simulate_batch(keys, X0, sc, n, _Hashable(axes), noise)


class _Hashable:
    """Wrap an ``in_axes`` prefix so it can be a static jit argument."""

    def __init__(self, tree: Any) -> None:
        self.tree = tree
        leaves, treedef = jax.tree.flatten(tree, is_leaf=lambda x: x is None)
        self._key = (treedef, tuple(leaves))

    def __hash__(self) -> int:
        return hash(self._key)

    def __eq__(self, other: Any) -> bool:
        return isinstance(other, _Hashable) and self._key == other._key


def broadcast_tree(tree: Any, n: int) -> Any:
    """Every leaf of ``tree`` repeated along a new leading axis of size ``n`` (a batch of copies)."""
    return jax.tree.map(lambda a: jnp.broadcast_to(jnp.asarray(a), (n,) + jnp.shape(a)), tree)


@jax.jit
def _reference_velocity(reference: Any, ts: jax.Array) -> jax.Array:
    """``dp_r/dt`` [m/s] of a trajectory pytree at the times ``ts`` (n,): shape (n, 2); one
    compiled program (op by op, the forward-mode derivative is a compilation per operation)."""
    return jax.vmap(jax.jacfwd(reference))(ts)


#: the keywords :func:`single_run` took before :class:`~.disturbances.DisturbanceSettings`, each
#: with the settings field that now says it
_REMOVED_KEYWORDS = {
    "disturbance_model": "model",
    "disturbance_hold": "hold",
    "disturbance_f_min": "f_min",
    "disturbance_f_max": "f_max",
    "disturbance_offset": "offset",
}


def _refusing_removed_keywords(fn: Callable[..., Any]) -> Callable[..., Any]:
    """``fn`` (:func:`single_run`), but a call with a keyword of :data:`_REMOVED_KEYWORDS` raises
    one ``TypeError`` line that gives its new form (outside ``fn``, so ``fn``'s own parameters
    stay the ones it reads)."""

    @functools.wraps(fn)
    def refusing(*args: Any, **kwargs: Any) -> Any:
        removed = [k for k in kwargs if k in _REMOVED_KEYWORDS]
        if removed:
            old = ", ".join(f"{k}=..." for k in removed)
            new = ", ".join(f"{_REMOVED_KEYWORDS[k]}=..." for k in removed)
            raise TypeError(
                f"{fn.__name__}({old}) is now {fn.__name__}(disturbance=DisturbanceSettings(level=..., {new}))"
            )
        return fn(*args, **kwargs)

    return refusing


def _check_amplitudes(noise: Any, level: Any) -> None:
    """Raise ``ValueError`` naming ``noise`` or ``disturbance`` where a component of the noise
    amplitude(s) or of the disturbance level(s) is negative or not finite."""
    for name, value in (("noise", noise), ("disturbance", level)):
        try:  # a list is checked element by element; tracers pass unchecked
            NONNEGATIVE.check(name, np.asarray(value, float) if isinstance(value, (list, tuple)) else value)
        except ValueError:
            raise ValueError(f"{name} = {value!r}: allowed is {NONNEGATIVE.allowed} (each component)") from None


def _columns(out: StepOutput, reference: Any) -> dict[str, Any]:
    """The NumPy columns of a one-vehicle batch's outputs ``out`` (:func:`single_run`'s), with
    the reference velocity ``dp_r/dt`` of the trajectory pytree ``reference`` at each sample."""
    X = np.asarray(out.X[0])
    pr = np.asarray(out.p_ref[0])
    t = np.asarray(out.t[0])
    ts = jnp.asarray(t)
    dref = np.asarray(_reference_velocity(reference, ts))
    return {
        "t": t,
        "x": X[:, 0],
        "y": X[:, 1],
        "theta": X[:, 2],
        "vx": X[:, 3],
        "vy": X[:, 4],
        "omega": X[:, 5],
        "x_ref": pr[:, 0],
        "y_ref": pr[:, 1],
        "theta_d": np.asarray(out.theta_d[0]),
        "Fs": np.asarray(out.Fs[0]),
        "Fp": np.asarray(out.Fp[0]),
        "vx_ref": dref[:, 0],
        "vy_ref": dref[:, 1],
        "theta_r": np.asarray(out.theta_r[0]),
        "theta_err": np.asarray(out.theta_err[0]),
    }


@_refusing_removed_keywords
def single_run(
    *,
    reference: Any,
    X0: Any,
    seed: int = 0,
    vehicle: VehicleParams | None = None,
    gains: Gains | None = None,
    run: RunSettings | None = None,
    noise: Any = 0.0,
    disturbance: Any = 0.0,
    model: VehicleParams | None = None,
    actuator: Actuator | None = None,
) -> dict[str, Any]:
    """One vehicle's full run as NumPy columns (the ``simulate`` command's CSV).

    vehicle: the true plant; model: the controller's model (default ``vehicle``).
    reference: a trajectory ``t -> (x_r, y_r)`` [m]: a pytree (:class:`~.reference.Circle`, ...),
    a plain function, or one returning a tuple (:func:`~.reference.as_trajectory`).

    noise: amplitude(s) of nu, scalar or (6,); disturbance: drawn from ``seed`` as a
    :class:`~.disturbances.DisturbanceSettings` says (level(s), model and its options, pinned
    offset), or a plain level, scalar or (3,), of the ``constant`` model;
    actuator: the fans (``None``: ideal).  Returns ``t, x, y, theta, vx, vy, omega,
    x_ref, y_ref, theta_d, Fs, Fp`` and ``vx_ref, vy_ref, theta_r, theta_err``.
    A negative or non-finite ``noise`` or disturbance level raises ``ValueError`` naming it;
    a keyword of the older form (``disturbance_model=...``, ...) a ``TypeError`` giving the new one.

    ```pycon
    >>> from hovercraft_jax import Circle, DisturbanceSettings, RunSettings
    >>> settings = DisturbanceSettings(level=0.05, model="sinusoid", f_min=0.1, f_max=0.4)
    >>> run = RunSettings(duration=0.4, substeps=1)  # one RK4 step per sample: quick to compile
    >>> cols = single_run(reference=Circle(2.0, 0.5), X0=[2, 0, 1.6, 0, 0.5, 0], run=run, disturbance=settings)
    >>> len(cols["t"]), [round(float(v), 2) for v in cols["t"][:3]], round(float(cols["x"][0]), 6)
    (10, [0.0, 0.04, 0.08], 2.0)
    >>> try:  # the older keywords name the new form
    ...     single_run(reference=Circle(2.0, 0.5), X0=[2, 0, 1.6, 0, 0.5, 0], disturbance_model="sinusoid")
    ... except TypeError as exc:
    ...     print(exc)
    single_run(disturbance_model=...) is now single_run(disturbance=DisturbanceSettings(level=..., model=...))

    ```
    """
    settings = disturbance_settings(disturbance)
    _check_amplitudes(noise, settings.level)
    reference = as_trajectory(reference)
    vehicle = vehicle or VehicleParams()
    dtype = jnp.result_type(float)
    key = vehicle_key(seed, 0, 0)
    dist = draw_disturbance(stream(key, "disturbance"), settings, dtype=dtype)
    sc = Scenario(
        vehicle=broadcast_tree(vehicle, 1),
        model=model or vehicle,
        gains=broadcast_tree(gains or Gains(), 1),
        reference=reference,
        run=run or RunSettings(),
        noise=jnp.broadcast_to(jnp.asarray(noise, dtype), (6,)),
        disturbance=broadcast_tree(dist, 1),
        actuator=None if actuator is None else broadcast_tree(actuator, 1),
    )
    keys = stream(key, "noise")[None]
    return _columns(simulate_batch(keys, jnp.asarray(X0, dtype)[None], sc), reference)
