"""Replay of a stored worst case: re-simulate the admissible realisation of a
``worst_cellNNN.npz`` (the vehicle's stored draws, the disturbance: its parameters, or its
per-sample values for the ``held`` model of the receding-horizon adversary, and the unit
noise sequence) through :func:`hovercraft_jax.core.simulate.simulate_batch`; the folder is
read through :func:`~.run.worstcase_run`."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from ...core.disturbances import Disturbance, held_disturbance, parametric_disturbance
from ...oracle import oracle_rollout
from ...study.build import build_cell
from .problem import Problem, Trace, make_worstcase_problem, trace_of
from .run import npz_name, stored_study, worstcase_run

__all__ = ["rerun_stored", "stored_disturbance", "stored_problem", "oracle_value", "oracle_rerun"]


def rerun_stored(folder: str | Path, cell: int, *, method: str | None = None) -> tuple[float, Trace]:
    """The window max of ||e|| [m] (over ``t >= transient``) and the full run of the worst
    realisation stored for cell ``cell`` in the ``worst-case`` output ``folder`` (``method``:
    that method's best instead, where the folder holds a method comparison).  The cell comes
    from the folder's study.toml, the vehicle's draws from the npz file (they replace the
    rebuilt ones), so the run is the stored one; in the precision the folder was written with,
    the value equals the reported ``worst_found`` (or ``METHOD_worst``) exactly."""
    pb, a, transient = stored_problem(folder, cell)
    pre = "" if method is None else f"{method}."
    dist = jax.tree.map(lambda x: x[None], stored_disturbance(a, pre, jnp.result_type(float)))
    noise = a.get(pre + "noise_unit")
    tr = trace_of(pb, dist, noise)
    return float(tr.e[tr.t >= transient].max()), tr


def stored_problem(folder: str | Path, cell: int) -> tuple[Problem, dict[str, np.ndarray], float]:
    """Cell ``cell`` of the worst-case run ``folder``: its problem (the cell from the folder's
    study.toml, the vehicle's draws from the npz file, replacing the rebuilt ones), the npz file's
    arrays and the window's start [s]."""
    run = worstcase_run(folder)
    study, opts = stored_study(run)
    c = build_cell(study.cells()[cell], study.settings)
    pb = make_worstcase_problem(c, seed=study.settings.seed, cell_index=cell, vehicle=int(opts.vehicle))
    a = run.arrays(npz_name(cell))
    fixed = (pb.X0, pb.noise_key, pb.vehicle, pb.gains, pb.actuator)
    paths, treedef = jax.tree_util.tree_flatten_with_path(fixed)
    stored = [jnp.asarray(a[f"draw.{jax.tree_util.keystr(p)}"], jnp.asarray(v).dtype) for p, v in paths]
    X0, key, vehicle, gains, actuator = jax.tree_util.tree_unflatten(treedef, stored)
    pb = dataclasses.replace(pb, X0=X0, noise_key=key, vehicle=vehicle, gains=gains, actuator=actuator)
    return pb, a, float(study.settings.transient)


def oracle_value(pb: Problem, held: Any, noise_unit: Any) -> float:
    """The window max of ||e|| [m] of a per-sample realisation (``held`` (samples, 3) about the
    cell's pinned offset, unit noise (samples, 6)) run through the independent NumPy closed loop
    (:func:`hovercraft_jax.oracle.oracle_rollout`, float64; ideal fans only)."""
    if pb.actuator is not None:
        raise ValueError("oracle_value: allowed is a cell with ideal fans (the oracle has no fan model)")
    held = np.asarray(held, np.float64)
    offset = pb.cell.draws.dist_offset
    if offset is not None:
        held = held + np.asarray(offset, np.float64)
    nu = np.asarray(pb.noise, np.float64) * np.asarray(noise_unit, np.float64)
    out = oracle_rollout(
        np.asarray(pb.X0, np.float64)[None],
        nu[:, None, :],
        reference=pb.cell.reference,
        vehicle=pb.vehicle,
        model=pb.cell.vehicle,
        gains=pb.gains,
        run=pb.cell.run,
        disturbance=held[:, None, :],
    )
    e = np.hypot(*(out["X"][0, :, :2] - out["p_ref"][0]).T)
    return float(e[out["t"] >= float(pb.cell.transient)].max())


def oracle_rerun(folder: str | Path, cell: int, *, method: str = "rollout") -> float:
    """:func:`oracle_value` of ``method``'s stored per-sample realisation of cell ``cell`` of the
    worst-case run ``folder`` (the worst's, ``method=""``, where the worst is one)."""
    pb, a, _ = stored_problem(folder, cell)
    pre = f"{method}." if method else ""
    if str(a.get(pre + "model", "")) != "held":
        raise ValueError(f"{folder}: cell {cell}: {method or 'the worst'} is no per-sample (held) realisation")
    return oracle_value(pb, a[pre + "held"], a[pre + "noise_unit"])


def stored_disturbance(a: Mapping[str, Any], pre: str = "", dtype: Any = None) -> Disturbance:
    """The (unbatched) disturbance a worst-case npz file's arrays ``a`` store under the prefix
    ``pre`` (``""``: the worst; ``"METHOD."``: that method's best): the ``held`` model where its
    ``model`` entry says so (the per-sample values ``held``), else the ``parametric`` one."""
    dtype = dtype or jnp.result_type(float)
    if pre + "model" in a and str(a[pre + "model"]) == "held":
        return held_disturbance(a["level"], a[pre + "held"], dtype=dtype)
    return parametric_disturbance(
        a["level"],
        pieces=a[pre + "pieces"],
        value=a[pre + "value"],
        amp=a[pre + "amp"],
        freq=a[pre + "freq"],
        phase=a[pre + "phase"],
        hold=a[pre + "hold"],
        bound=str(a["bound"]),
        dtype=dtype,
    )
