"""The ``worst-case`` command's work: per cell the random Monte Carlo, random constant
draws with the fixed vehicle's noise and start, and the CEM search; typed results and
their files (``worst_cellNNN.npz``, ``worstcase.csv``, ``history.csv``)."""

from __future__ import annotations

import csv
import dataclasses
import io
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from ...core.disturbances import Disturbance
from ...core.keys import vehicle_key
from ...mc import draw_vehicles
from ...study.build import build_cell
from ...study.parse import Study
from ...study.sweep import run_cell_config
from ...util.io import atomic_write_bytes, atomic_write_text
from .cem import Generation, cem
from .options import WorstCaseOptions
from .problem import Problem, Trace, evaluate, make_problem, worst_trace
from .space import SearchSpace, constant_params

__all__ = [
    "Quantiles",
    "CellResult",
    "search_cell",
    "run_worst_case",
    "search_work",
    "SEARCH_COMPILATIONS",
    "npz_path",
    "write_cell",
    "write_tables",
    "csv_text",
]


@dataclass(frozen=True)
class Quantiles:
    """p50, p99 and max of a set of ultimate errors [m] (NaN: no values)."""

    p50: float = math.nan
    p99: float = math.nan
    max: float = math.nan

    @classmethod
    def of(cls, ult: Any) -> Quantiles:
        """The quantiles of ``ult`` (a non-empty array)."""
        u = np.asarray(ult, float)
        return cls(p50=float(np.quantile(u, 0.5)), p99=float(np.quantile(u, 0.99)), max=float(u.max()))


@dataclass(frozen=True)
class CellResult:
    """One cell's search and its comparisons.

    values: the cell's swept values (name -> value) and label their text; worst_found
    [m]: the search's best ultimate error; worst_trace_max [m]: max ||e|| over the window
    of the worst trace; mc: the random Monte Carlo's quantiles over its ``mc_vehicles``
    vehicles (``mc_diverged`` of them diverged, left out), ``mc_ult`` its ultimate
    errors; fixed: quantiles of ``fixed_random_n`` random constant draws with the fixed
    vehicle's noise and start; evals: population x generations; wall_s [s]; history:
    the search by generation; z: the worst search vector, disturbance its decoded
    (unbatched) disturbance, level (3,), bound; trace: the run of z, trace0: the run of
    the fixed vehicle's own random draw.
    """

    cell: int
    values: dict[str, Any]
    label: str
    worst_found: float
    worst_trace_max: float
    mc_vehicles: int
    mc_diverged: int
    mc: Quantiles
    mc_ult: np.ndarray
    fixed_random_n: int
    fixed: Quantiles
    evals: int
    wall_s: float
    history: tuple[Generation, ...]
    z: np.ndarray
    disturbance: Disturbance
    level: np.ndarray
    bound: str
    trace: Trace
    trace0: Trace

    def row(self) -> dict[str, Any]:
        """The cell's row of ``worstcase.csv`` (column -> value, in column order)."""
        mc, fixed = self.mc, self.fixed
        return {
            "cell": self.cell,
            **self.values,
            "worst_found": self.worst_found,
            "worst_trace_max": self.worst_trace_max,
            "mc_vehicles": self.mc_vehicles,
            "mc_diverged": self.mc_diverged,
            "mc_p50": mc.p50,
            "mc_p99": mc.p99,
            "mc_max": mc.max,
            "fixed_random_n": self.fixed_random_n,
            "fixed_random_p50": fixed.p50,
            "fixed_random_p99": fixed.p99,
            "fixed_random_max": fixed.max,
            "ratio_mc_max": float(self.worst_found / mc.max) if mc.max > 0 else math.nan,
            "ratio_fixed_max": float(self.worst_found / fixed.max) if fixed.max > 0 else math.nan,
            "evals": self.evals,
            "wall_s": self.wall_s,
        }

    def history_rows(self) -> list[dict[str, Any]]:
        """The cell's rows of ``history.csv``."""
        return [{"cell": self.cell, **dataclasses.asdict(h)} for h in self.history]

    def arrays(self) -> dict[str, np.ndarray]:
        """The content of ``worst_cellNNN.npz``."""
        d = self.disturbance
        return {
            "z": self.z,
            "t": self.trace.t,
            "e": self.trace.e,
            "delta": self.trace.delta,
            "X": self.trace.X,
            "p_ref": self.trace.p_ref,
            "e_random_vehicle": self.trace0.e,
            "delta_random_vehicle": self.trace0.delta,
            "pieces": np.asarray(d.pieces),
            "value": np.asarray(d.value),
            "amp": np.asarray(d.amp),
            "freq": np.asarray(d.freq),
            "phase": np.asarray(d.phase),
            "level": self.level,
            "hold": np.asarray(d.hold),
            "bound": np.asarray(self.bound),
            "mc_ult": self.mc_ult,
        }


def _unit(value: np.ndarray, level: np.ndarray) -> np.ndarray:
    """Disturbance values as fractions of the level (0 where the level is 0)."""
    return np.where(level > 0, value / np.where(level > 0, level, 1.0), 0.0)


def _score(pb: Problem, space: SearchSpace) -> Callable[[np.ndarray], np.ndarray]:
    """The search's objective: a batch of search vectors (P, D) -> ultimate errors (P,) [m]."""
    dtype = jnp.result_type(float)

    def score(z: np.ndarray) -> np.ndarray:
        return evaluate(pb, space.decode(jnp.asarray(z, dtype), pb.level))[0]

    return score


def search_cell(
    study: Study, opts: WorstCaseOptions, i: int, *, progress: Callable[[int, int, float], None] | None = None
) -> CellResult:
    """Cell ``i`` of ``study``: the random Monte Carlo (all the study's vehicles,
    :func:`hovercraft_jax.study.sweep.run_cell_config`), ``opts.random_fixed`` random
    constant draws with the fixed vehicle's noise and start, and the CEM search.
    ``progress(generation, generations, best)`` is called after each generation (0: the
    random constant draws, when they seed the search)."""
    dtype = jnp.result_type(float)
    s = study.settings
    cfg = study.cells()[i]
    values = study.cell_values()[i]
    cell = build_cell(cfg, s)
    t0 = time.perf_counter()
    mc = run_cell_config(study, i, cfg)
    mc_ok = ~np.asarray(mc["diverged"], bool)
    mcq = Quantiles.of(np.asarray(mc["ult"])[mc_ok]) if mc_ok.any() else Quantiles()
    pb = make_problem(cell, seed=s.seed, cell_index=i, vehicle=int(opts.vehicle))
    space = opts.space(s.duration)
    level = np.asarray(pb.level, float)
    fixed = Quantiles()
    n_fixed = int(opts.random_fixed)
    z_fixed = None
    if n_fixed:
        keys = jax.vmap(partial(vehicle_key, s.seed, i))(jnp.arange(n_fixed))
        dval = np.asarray(draw_vehicles(keys, cell)[2].value, float)
        z_fixed = constant_params(space, _unit(dval, level))
        ult_f, _ = evaluate(pb, space.decode(jnp.asarray(z_fixed, dtype), pb.level))
        fixed = Quantiles.of(ult_f)
    res = cem(
        _score(pb, space),
        space.dim,
        population=int(opts.population),
        generations=int(opts.generations),
        elite_frac=float(opts.elite_frac),
        sigma0=float(opts.sigma0),
        seed=int(opts.search_seed) + 1000 * i,
        init_population=z_fixed if opts.seeded and z_fixed is not None else None,
        callback=None if progress is None else _progress_callback(progress, int(opts.generations)),
    )
    tr = worst_trace(pb, space, res.best_z)
    own = np.asarray(draw_vehicles(vehicle_key(s.seed, i, int(opts.vehicle))[None], cell)[2].value[0], float)
    tr0 = worst_trace(pb, space, constant_params(space, _unit(own, level)[None])[0])  # its own Monte Carlo draw
    dist = space.decode(jnp.asarray(res.best_z[None], dtype), pb.level)
    win = tr.t >= float(s.transient)
    return CellResult(
        cell=i,
        values=dict(values),
        label=", ".join(f"{k} = {v}" for k, v in values.items()) or f"cell {i}",
        worst_found=float(res.best_score),
        worst_trace_max=float(tr.e[win].max()),
        mc_vehicles=int(mc_ok.size),
        mc_diverged=int((~mc_ok).sum()),
        mc=mcq,
        mc_ult=np.asarray(mc["ult"]),
        fixed_random_n=n_fixed,
        fixed=fixed,
        evals=int(opts.population) * int(opts.generations),
        wall_s=time.perf_counter() - t0,
        history=res.history,
        z=res.best_z,
        disturbance=jax.tree.map(lambda a: np.asarray(a[0]), dist),
        level=level,
        bound=space.bound,
        trace=tr,
        trace0=tr0,
    )


def _progress_callback(
    progress: Callable[[int, int, float], None], generations: int
) -> Callable[[int, np.ndarray, np.ndarray], None]:
    best = [-math.inf]

    def callback(g: int, z: np.ndarray, scores: np.ndarray) -> None:
        best[0] = max(best[0], float(np.max(scores)))
        progress(g, generations, best[0])

    return callback


def run_worst_case(
    study: Study,
    opts: WorstCaseOptions,
    chosen: Sequence[int],
    *,
    out: Path | None = None,
    log: Callable[[str], None] | None = None,
    progress: Callable[[int, int, int, float], None] | None = None,
) -> list[CellResult]:
    """The ``worst-case`` command's work: :func:`search_cell` for each of the cells ``chosen``
    of ``study``.  With ``out``, each cell's ``worst_cellNNN.npz`` is written as it is done;
    ``log`` gets one line per cell; ``progress(cell, generation, generations, best)`` one call
    per generation."""
    results = []
    for i in chosen:
        r = search_cell(study, opts, i, progress=None if progress is None else partial(progress, i))
        if out is not None:
            write_cell(out, r)
        results.append(r)
        if log is not None:
            log(
                f"cell {i}: worst {r.worst_found:.4f} m vs MC max {r.mc.max:.4f} m, fixed-noise random max "
                f"{r.fixed.max:.4f} m ({r.wall_s:.1f} s)"
            )
    return results


#: functions a cell's search compiles besides the Monte Carlo chunk (the objective at the
#: random-draw and the population batch sizes, the traces)
SEARCH_COMPILATIONS = 3


def search_work(study: Study, opts: WorstCaseOptions, chosen: Sequence[int]) -> int:
    """The vehicle-samples of the searches of cells ``chosen`` beyond their random Monte Carlo:
    the random constant draws, every generation's population and the two traces."""
    s = study.settings
    cfgs = study.cells()
    per_run = int(opts.random_fixed) + int(opts.population) * int(opts.generations) + 2
    return sum(per_run * int(round(float(s.duration) / float(cfgs[i].run.Ts))) for i in chosen)


def npz_path(out: Path, i: int) -> Path:
    """The path of cell ``i``'s arrays in output folder ``out``."""
    return Path(out) / f"worst_cell{i:03d}.npz"


def write_cell(out: Path, result: CellResult) -> Path:
    """Write ``worst_cellNNN.npz`` (:meth:`CellResult.arrays`) atomically; returns its path."""
    buf = io.BytesIO()
    np.savez_compressed(buf, **result.arrays())
    path = npz_path(out, result.cell)
    atomic_write_bytes(path, buf.getvalue())
    return path


def csv_text(rows: list[dict[str, Any]]) -> str:
    """CSV of ``rows`` (the first row's keys are the columns; floats as ``repr``)."""
    buf = io.StringIO()
    if rows:
        w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
        w.writeheader()
        for r in rows:
            w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in r.items()})
    return buf.getvalue()


def write_tables(out: Path, results: Sequence[CellResult]) -> list[Path]:
    """Write ``worstcase.csv`` (one row per cell) and ``history.csv`` (one row per cell and
    generation) into ``out``; returns their paths."""
    out = Path(out)
    paths = [out / "worstcase.csv", out / "history.csv"]
    atomic_write_text(paths[0], csv_text([r.row() for r in results]))
    atomic_write_text(paths[1], csv_text([h for r in results for h in r.history_rows()]))
    return paths
