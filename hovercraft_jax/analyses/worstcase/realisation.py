"""A stored realisation of the worst-case search: what it is (:class:`Realisation`), how a method
run's best becomes one (:func:`realisation_of`: a search vector decoded, or the receding-horizon
adversary's per-sample sequence as the ``held`` model), the arrays it is stored as, and the check
that every stored one is admissible, sample by sample in the stored precision."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from ...core.disturbances import Disturbance, disturbance_fn, held_disturbance
from .adversary import admissibility_errors
from .compare import SearchRun
from .space import decode_joint

__all__ = ["Realisation", "realisation_of", "realisation_errors", "check_admissible", "disturbance_arrays"]

#: the stored parameters of a parametric disturbance
_PARAMS = ("pieces", "value", "amp", "freq", "phase", "hold")


@dataclass(frozen=True)
class Realisation:
    """A stored admissible realisation: search vector ``z`` (empty for the adversary's per-sample
    realisation), its decoded (unbatched) ``disturbance`` (``parametric``, or ``held``), its unit
    noise (samples, 6) (``None``: the vehicle's key noise), ``worst`` [m], the window max of
    ||e|| of its replay (:func:`replay`), and ``search_worst`` [m] the value the search found for it."""

    z: np.ndarray
    disturbance: Disturbance
    noise: np.ndarray | None
    worst: float
    search_worst: float = math.nan


def disturbance_arrays(d: Disturbance) -> dict[str, np.ndarray]:
    """A stored realisation's disturbance fields: the ``parametric`` parameters (:data:`_PARAMS`),
    or for a ``held`` one its model name and its per-sample values ``held`` (samples, 3)."""
    if d.model == "held":
        return {"model": np.asarray("held"), "held": np.asarray(d.samples)}
    return {k: np.asarray(getattr(d, k)) for k in _PARAMS}


def realisation_of(pb: Any, joint: Any, run: SearchRun) -> tuple[Disturbance, jax.Array | None]:
    """The batched (one member) disturbance and unit noise (1, samples, 6) (``None``: the vehicle's
    key noise) of a method run's best: its search vector decoded, or the adversary's per-sample
    realisation (the ``held`` model)."""
    dtype = jnp.result_type(float)
    if run.held is not None:
        dist = jax.tree.map(lambda a: a[None], held_disturbance(pb.level, run.held, dtype=dtype))
        return dist, jnp.asarray(run.noise_unit, dtype)[None]
    n, Ts = pb.cell.run.n_samples(), pb.cell.run.Ts
    return decode_joint(joint, jnp.asarray(run.best_z[None], dtype), pb.level, n, Ts)


def realisation_errors(r: Realisation, level: Any, n_samples: int, Ts: float, bound: str) -> list[str]:
    """What makes a stored realisation inadmissible (empty: admissible), sample by sample in the
    stored precision (:func:`~.adversary.admissibility_errors`): its unit noise (``None``: the
    key's, in [-1, 1] by construction) and its disturbance about the pinned offset at the
    ``n_samples`` samples (period ``Ts`` [s]): a ``held`` one's stored values, a ``parametric``
    one's signal at each sample time."""
    d = r.disturbance
    if d.model == "held":
        delta = np.asarray(d.samples)
    else:
        dtype = jnp.result_type(float)
        one = jax.tree.map(jnp.asarray, d)
        ks = jnp.arange(n_samples)
        t = ks.astype(dtype) * jnp.asarray(Ts, dtype)
        delta = np.asarray(jax.vmap(lambda tt, kk: disturbance_fn(one, tt, kk)(tt))(t, ks))
    u = np.zeros((len(delta), 6), delta.dtype) if r.noise is None else np.asarray(r.noise)
    return admissibility_errors(u, delta, np.asarray(level), bound)


def check_admissible(pb: Any, bound: str, realisations: Mapping[str, Realisation]) -> None:
    """Raise ``RuntimeError`` unless every realisation to be stored is admissible
    (:func:`realisation_errors`): a search that left the admissible set is a bug, not a result."""
    n, Ts = pb.cell.run.n_samples(), float(pb.cell.run.Ts)
    for name, r in realisations.items():
        errs = realisation_errors(r, pb.level, n, Ts, bound)
        if errs:
            raise RuntimeError(f"the {name} realisation is not admissible: {'; '.join(errs)}")
