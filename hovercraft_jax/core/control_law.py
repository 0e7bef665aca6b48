"""The controller interface: any sampled, discrete-input (or continuous) tracking law.

A control law is a frozen dataclass with no array fields (a static object: equal laws share
one compilation) that declares

- ``name`` (str) and ``discrete`` (bool: its commands are in {-1, 0, +1}, else in [-1, 1]);
- ``gains_type``: a frozen pytree dataclass of named floats, each a
  :func:`~hovercraft_jax.core.checks.param` with a default and a validator (like
  :class:`~hovercraft_jax.core.params.Gains`), the law's own gains;
- ``init_memory(dtype)``: its carried state before the first sample (a pytree of arrays);
- ``control(measurement, reference, gains, model, memory) -> (commands, memory, signals)``: pure
  and jittable; ``measurement`` a :class:`Measurement`, ``reference`` the flat reference
  (:class:`~hovercraft_jax.core.reference.FlatReference`) at the sample on the law's ``model``
  (the nominal :class:`~hovercraft_jax.core.params.VehicleParams`), ``commands`` the fans'
  commands ``(cs, cp)`` as one array of shape (2,), ``signals`` a dict of named scalar
  diagnostics (``sign_u1``/``sign_u2``: the signs whose changes the Monte Carlo counts as
  switches; ``theta_d``/``theta_err``: the desired heading and the heading error [rad] the
  orientation metric reads; all optional);
- optionally ``smooth_control(..., width)``: a differentiable surrogate of the same law for
  the worst-case search's gradient method (``has_smoothed``).

The paper's cascade law (``"paper"``) and the two baselines (``"nearest"``, ``"continuous"``)
are implementations (:data:`BUILT_IN`); a plugin (``"module:attr"`` in a study) is any object
that follows the interface, registered under its spec by the study layer (:func:`register_law`)
and checked on a short validation run (:func:`validation_problem`).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any, ClassVar

import jax
import jax.numpy as jnp

from .baselines import baseline_commands
from .controller import cascade_control
from .params import Gains, VehicleParams
from .plant import fan_commands, smooth_fan_commands
from .reference import FlatReference

__all__ = [
    "Measurement",
    "ControlLaw",
    "PaperLaw",
    "BaselineLaw",
    "BUILT_IN",
    "register_law",
    "law_of",
    "is_built_in",
    "own_gains",
    "has_smoothed",
    "gain_names",
    "commands_allowed",
    "switch_signals",
]


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Measurement:
    """What a law sees at one sample: ``pose`` (3,) the measured ``(x, y, theta)`` [m, m, rad],
    ``vel`` (3,) the velocity estimate ``(vx, vy, omega)`` [m/s, m/s, rad/s] (the run's
    ``velocity`` mode), ``t`` the sample time [s] and ``Ts`` the control period [s]."""

    pose: jax.Array
    vel: jax.Array
    t: jax.Array
    Ts: jax.Array


class ControlLaw:
    """Base class of control laws (see the module docstring); subclasses are frozen dataclasses."""

    name: ClassVar[str] = "law"
    discrete: ClassVar[bool] = True
    gains_type: ClassVar[type] = Gains

    def init_memory(self, dtype: Any) -> Any:
        """The memory before the first sample (default: none, an empty tuple)."""
        return ()

    def control(
        self, measurement: Measurement, reference: FlatReference, gains: Any, model: VehicleParams, memory: Any
    ) -> tuple[jax.Array, Any, dict[str, jax.Array]]:
        """Commands (2,) in [-1, 1], the next memory and the signals of one sample."""
        raise NotImplementedError


def _paper_signals(out: Any) -> dict[str, jax.Array]:
    return {
        "sign_u1": out.sign_u1,
        "sign_u2": out.sign_u2,
        "theta_d": out.theta_d,
        "theta_err": out.theta_err,
        "s1": out.s1,
        "s_theta": out.s_theta,
    }


def _no_decision(dtype: Any) -> tuple[jax.Array, jax.Array]:
    """The cascade's held signs of (19) and (30) before the first sample: both 0."""
    zero = jnp.zeros((), dtype)
    return (zero, zero)


@dataclass(frozen=True)
class PaperLaw(ControlLaw):
    """The paper's cascade law (11)-(30): the hysteresis signs of (19)/(30) (memory: the held
    signs ``(sig1, sig2)``, 0 before the first decision) and the fans of Table 2."""

    name: ClassVar[str] = "paper"
    discrete: ClassVar[bool] = True

    def init_memory(self, dtype: Any) -> tuple[jax.Array, jax.Array]:
        """No decision yet: both held signs 0."""
        return _no_decision(dtype)

    def control(
        self, measurement: Measurement, reference: FlatReference, gains: Gains, model: VehicleParams, memory: Any
    ) -> tuple[jax.Array, Any, dict[str, jax.Array]]:
        """(19), (30) and Table 2 on the measured state."""
        out = cascade_control(measurement.pose, measurement.vel, reference, gains, model, memory[0], memory[1])
        cmd = jnp.stack(fan_commands(out.sign_u1, out.sign_u2))  # Table 2
        return cmd, (out.sig1, out.sig2), _paper_signals(out)

    def smooth_control(
        self,
        measurement: Measurement,
        reference: FlatReference,
        gains: Gains,
        model: VehicleParams,
        memory: Any,
        width: Any,
    ) -> tuple[jax.Array, Any, dict[str, jax.Array]]:
        """The smoothed surrogate of width ``width``: tanh signs, Table 2 interpolated."""
        out = cascade_control(measurement.pose, measurement.vel, reference, gains, model, memory[0], memory[1], width)
        cmd = jnp.stack(smooth_fan_commands(out.sign_u1, out.sign_u2))
        return cmd, (out.sig1, out.sig2), _paper_signals(out)


@dataclass(frozen=True)
class BaselineLaw(ControlLaw):
    """A baseline of :mod:`~hovercraft_jax.core.baselines` on the cascade's signals (memory: the
    cascade's held signs, whose changes count as switches): ``mode`` ``"nearest"`` (discrete)
    or ``"continuous"``."""

    mode: str = "nearest"

    @property
    def name(self) -> str:  # type: ignore[override]
        return self.mode

    @property
    def discrete(self) -> bool:  # type: ignore[override]
        return self.mode == "nearest"

    def init_memory(self, dtype: Any) -> tuple[jax.Array, jax.Array]:
        """The cascade's: no decision yet."""
        return _no_decision(dtype)

    def control(
        self, measurement: Measurement, reference: FlatReference, gains: Gains, model: VehicleParams, memory: Any
    ) -> tuple[jax.Array, Any, dict[str, jax.Array]]:
        """The boundary-layer law of :func:`~hovercraft_jax.core.baselines.baseline_inputs`."""
        out = cascade_control(measurement.pose, measurement.vel, reference, gains, model, memory[0], memory[1])
        cmd = jnp.stack(baseline_commands(out, reference, gains, model, self.mode, Ts=measurement.Ts))
        return cmd, (out.sig1, out.sig2), _paper_signals(out)


#: the built-in laws by the name a study uses
BUILT_IN: dict[str, ControlLaw] = {
    "paper": PaperLaw(),
    "nearest": BaselineLaw("nearest"),
    "continuous": BaselineLaw("continuous"),
}
_PLUGINS: dict[str, ControlLaw] = {}


def _spec_key(spec: str) -> str:
    """A plugin's registry key: ``module:attr@STUDY`` as written (the study file fixes its folder)."""
    return spec


def register_law(spec: str, law: Any) -> None:
    """Make ``law`` the law of controller name ``spec`` (a plugin's ``module:attr@STUDY``)."""
    _PLUGINS[_spec_key(spec)] = law


def is_built_in(name: str) -> bool:
    """Whether ``name`` is one of the built-in laws (:data:`BUILT_IN`)."""
    return name in BUILT_IN


def law_of(name: str) -> Any:
    """The law of controller name ``name``: a built-in, or a plugin registered under it
    (a ``ValueError`` naming it when none is)."""
    if name in BUILT_IN:
        return BUILT_IN[name]
    try:
        return _PLUGINS[_spec_key(name)]
    except KeyError:
        raise ValueError(
            f"run.controller = {name!r}: no such law; allowed is {', '.join(BUILT_IN)} or a plugin "
            "'module:attr' loaded by a study"
        ) from None


def own_gains(controller: str) -> bool:
    """Whether the law named ``controller`` has gains of its own (a plugin whose ``gains_type`` is
    not :class:`~.params.Gains`): study keys ``controller_gains.NAME``, drawn from a stream of their
    own.  A built-in law, and a plugin on the paper's :class:`~.params.Gains`, use ``gains.*``."""
    return not is_built_in(controller) and law_of(controller).gains_type is not Gains


def has_smoothed(law: Any) -> bool:
    """Whether ``law`` gives a differentiable surrogate ``smooth_control(..., width)`` (the
    worst-case search's gradient method needs one)."""
    return callable(getattr(law, "smooth_control", None))


def gain_names(law: Any) -> tuple[str, ...]:
    """The names of a law's gains (the fields of its ``gains_type``)."""
    return tuple(f.name for f in fields(law.gains_type))


def commands_allowed(law: Any, cmd: Any) -> jax.Array:
    """Whether each command of ``cmd`` is in the law's declared set: {-1, 0, +1} for a
    discrete law, [-1, 1] otherwise (NaN is never allowed)."""
    cmd = jnp.asarray(cmd)
    if law.discrete:
        return (cmd == -1) | (cmd == 0) | (cmd == 1)
    return (cmd >= -1) & (cmd <= 1)


def switch_signals(signals: dict[str, Any], cmd: jax.Array) -> jax.Array:
    """The two values (2,) whose changes from sample to sample count as switches: the signals
    ``sign_u1``, ``sign_u2`` when the law gives them, else the fan commands."""
    if "sign_u1" in signals and "sign_u2" in signals:
        return jnp.stack([jnp.asarray(signals["sign_u1"]), jnp.asarray(signals["sign_u2"])]).astype(cmd.dtype)
    return cmd
