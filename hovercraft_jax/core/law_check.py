"""The validation run of a control law: is it one, is it jittable, are its shapes and commands right.

A plugin law (:mod:`~hovercraft_jax.core.control_law`) is user code; before any Monte Carlo
work the study layer runs :func:`validation_problem` on the cell's nominal vehicle, noise free,
for a few samples, and refuses the law with the one line it returns.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from .control_law import Measurement, commands_allowed
from .plant import fan_forces, integrate_inputs, normalised_inputs
from .reference import flat_reference

__all__ = ["VALIDATION_SAMPLES", "interface_problem", "validation_problem"]

#: samples of the validation run (enough for a law's memory to be used at least once)
VALIDATION_SAMPLES = 25


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text[:300]}"


def interface_problem(law: Any) -> str | None:
    """What keeps ``law`` from being a control law (None: nothing): a ``control`` method, a
    boolean ``discrete``, a ``gains_type`` dataclass whose fields all have defaults, an
    ``init_memory`` method, and a hashable, comparable object (it is a static argument)."""
    if not callable(getattr(law, "control", None)):
        return "is not a control law: it has no control(measurement, reference, gains, model, memory) method"
    if not isinstance(getattr(law, "discrete", None), bool):
        return "is not a control law: its 'discrete' is not True or False"
    gt = getattr(law, "gains_type", None)
    if not (isinstance(gt, type) and dataclasses.is_dataclass(gt)):
        return "is not a control law: its gains_type is not a dataclass of named gains"
    missing = [f.name for f in dataclasses.fields(gt) if f.default is dataclasses.MISSING]
    if missing:
        return f"is not a control law: gains {missing} of its gains_type have no default"
    if not callable(getattr(law, "init_memory", None)):
        return "is not a control law: it has no init_memory(dtype) method"
    try:
        hash(law)
    except TypeError:
        return "is not a control law: it is not hashable (make it a frozen dataclass)"
    return None


def _shape_problem(law: Any, out: Any, memory0: Any) -> str | None:
    """The shapes of one sample's ``(commands, memory, signals)`` against the interface."""
    if not (isinstance(out, tuple) and len(out) == 3):
        return "control(...) must return (commands, memory, signals); got " + type(out).__name__
    cmd, memory, signals = out
    if getattr(cmd, "shape", None) != (2,):
        return f"wrong shape: commands have shape {getattr(cmd, 'shape', None)}; allowed is (2,) (cs, cp)"
    if jax.tree.structure(memory) != jax.tree.structure(memory0):
        return (
            f"wrong shape: memory {jax.tree.structure(memory)} differs from init_memory's {jax.tree.structure(memory0)}"
        )
    for a, b in zip(jax.tree.leaves(memory), jax.tree.leaves(memory0), strict=True):
        if a.shape != jnp.shape(b):
            return f"wrong shape: a memory leaf has shape {a.shape}; init_memory gives {jnp.shape(b)}"
    if not isinstance(signals, dict):
        return f"signals must be a dict of named scalars; got {type(signals).__name__}"
    for name, v in signals.items():
        if getattr(v, "shape", None) != ():
            return f"wrong shape: signals[{name!r}] has shape {getattr(v, 'shape', None)}; allowed is a scalar"
    return None


def validation_problem(
    law: Any, gains: Any, model: Any, reference: Any, run: Any, X0: Any, n_samples: int = VALIDATION_SAMPLES
) -> str | None:
    """Run ``law`` for ``n_samples`` samples of the nominal vehicle ``model`` (the plant is the
    model, no noise, no disturbance, ideal fans, from ``X0`` (6,)) on ``reference`` with ``run``'s
    period and family, and say what is wrong (None: nothing): not a control law
    (:func:`interface_problem`), not jittable (an error while tracing), wrong shapes, or a
    command outside its declared set ({-1, 0, +1} if ``discrete``, else [-1, 1]) at some sample."""
    problem = interface_problem(law)
    if problem is not None:
        return problem
    dtype = jnp.result_type(float)
    Ts = jnp.asarray(run.Ts, dtype)
    try:
        memory0 = jax.tree.map(lambda a: jnp.asarray(a, dtype), law.init_memory(dtype))
    except Exception as exc:  # noqa: BLE001 - any failure of user code is one line
        return f"init_memory failed: {_one_line(exc)}"

    def sample(X: Any, memory: Any, k: Any) -> Any:
        t = k.astype(dtype) * Ts
        ref = flat_reference(reference, t, model, run.family)
        return law.control(Measurement(pose=X[:3], vel=X[3:], t=t, Ts=Ts), ref, gains, model, memory)

    X = jnp.asarray(X0, dtype)
    try:
        out = jax.eval_shape(sample, X, memory0, jnp.zeros((), jnp.int32))
    except Exception as exc:  # noqa: BLE001
        return f"not jittable: {_one_line(exc)}"
    problem = _shape_problem(law, out, memory0)
    if problem is not None:
        return problem

    def loop(X: Any, memory: Any) -> Any:
        def body(c: Any, k: Any) -> Any:
            X, mem = c
            cmd, mem, _ = sample(X, mem, k)
            cmd = cmd.astype(dtype)
            u1, u2 = normalised_inputs(*fan_forces(jnp.clip(cmd[0], -1, 1), jnp.clip(cmd[1], -1, 1), model), model)
            zero = jnp.zeros((3,), dtype)
            X = integrate_inputs(X, lambda tt: (u1, u2), lambda tt: zero, model, k.astype(dtype) * Ts, Ts, run.substeps)
            return (X, mem), cmd

        return jax.lax.scan(body, (X, memory), jnp.arange(n_samples))[1]

    try:
        cmds = np.asarray(jax.jit(loop)(X, memory0))
    except Exception as exc:  # noqa: BLE001
        return f"not jittable: {_one_line(exc)}"
    ok = np.asarray(commands_allowed(law, cmds))
    if not ok.all():
        k, j = np.argwhere(~ok)[0]
        allowed = "{-1, 0, +1} (discrete = True)" if law.discrete else "[-1, 1]"
        return f"gives command {'cs' if j == 0 else 'cp'} = {float(cmds[k, j])!r} at sample {k}; allowed is {allowed}"
    return None
