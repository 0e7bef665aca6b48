"""Replay of a stored worst case: re-simulate the admissible realisation of a
``worst_cellNNN.npz`` (the vehicle's stored draws, the disturbance parameters and the
unit noise sequence) through :func:`hovercraft_jax.core.simulate.simulate_batch`; the folder is
read through :func:`~.run.worstcase_run`."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import jax
import jax.numpy as jnp

from ...core.disturbances import parametric_disturbance
from ...study.build import build_cell
from .problem import Trace, make_problem, trace_of
from .run import npz_name, stored_study, worstcase_run

__all__ = ["replay"]


def replay(folder: str | Path, cell: int, *, method: str | None = None) -> tuple[float, Trace]:
    """The window max of ||e|| [m] (over ``t >= transient``) and the full run of the worst
    realisation stored for cell ``cell`` in the ``worst-case`` output ``folder`` (``method``:
    that method's best instead, where the folder holds a method comparison).  The cell comes
    from the folder's study.toml, the vehicle's draws from the npz file (they replace the
    rebuilt ones), so the run is the stored one; in the precision the folder was written with,
    the value equals the reported ``worst_found`` (or ``METHOD_worst``) exactly."""
    run = worstcase_run(folder)
    study, opts = stored_study(run)
    c = build_cell(study.cells()[cell], study.settings)
    pb = make_problem(c, seed=study.settings.seed, cell_index=cell, vehicle=int(opts.vehicle))
    a = run.arrays(npz_name(cell))
    dtype = jnp.result_type(float)
    fixed = (pb.X0, pb.noise_key, pb.vehicle, pb.gains, pb.actuator)
    paths, treedef = jax.tree_util.tree_flatten_with_path(fixed)
    stored = [jnp.asarray(a[f"draw.{jax.tree_util.keystr(p)}"], jnp.asarray(v).dtype) for p, v in paths]
    X0, key, vehicle, gains, actuator = jax.tree_util.tree_unflatten(treedef, stored)
    pb = dataclasses.replace(pb, X0=X0, noise_key=key, vehicle=vehicle, gains=gains, actuator=actuator)
    pre = "" if method is None else f"{method}."
    dist = parametric_disturbance(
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
    dist = jax.tree.map(lambda x: x[None], dist)
    noise = a.get(pre + "noise_unit")
    tr = trace_of(pb, dist, noise)
    return float(tr.e[tr.t >= float(study.settings.transient)].max()), tr
