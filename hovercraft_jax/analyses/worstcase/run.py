"""The ``worst-case`` command's work: per cell the random Monte Carlo, random constant
draws with the fixed vehicle's noise and start, and the CEM search; typed results and
the names of their files in the run folder (``worst_cellNNN.npz``, ``worstcase.csv``,
``history.csv``, and with a method comparison ``runs.csv``, ``curves.csv``: written by
:mod:`.save`), and the folder read back (:func:`worstcase_run`)."""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Mapping, Sequence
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
from ...study.parse import Study, parse_study
from ...study.reading import read_toml
from ...study.run_folder import STUDY_FILE, Run, RunFolderError, load_run
from ...study.sweep import run_cell_config
from .cem import CemGeneration, cem
from .cem import stalled as search_stalled
from .compare import (
    REQUIREMENT_FACTOR,
    REQUIREMENTS,
    MethodComparison,
    SearchRun,
    compare_methods,
    rollout_run,
    true_objective,
)
from .options import WorstCaseOptions, resolve_search, worstcase_options
from .problem import Trace, evaluate_candidates, make_worstcase_problem, trace_of, worst_trace
from .realisation import Realisation, check_admissible, disturbance_arrays, realisation_of
from .space import constant_params

__all__ = [
    "Quantiles",
    "CellResult",
    "search_cell",
    "cell_search",
    "run_worst_case",
    "TABLES",
    "cell_label",
    "npz_name",
    "worstcase_run",
    "stored_study",
    "read_worstcase_rows",
]

#: the tables of a worst-case run folder (the last two only with a method comparison)
TABLES = ("worstcase.csv", "history.csv", "runs.csv", "curves.csv")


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
    the fixed vehicle's own random draw; noise: z's unit noise (samples, 6) (``None``: the
    vehicle's key noise); comparison: the method comparison (``None``: one CEM search, then
    worst_found is the search's score, else the replayed window max of z); methods: each
    method's best realisation; draws: the vehicle's fixed draws (name -> array); search: what
    was searched (``("disturbance",)`` or ``("disturbance", "noise")``); worst_search [m]: the
    search's own value of the stored worst (worst_found is its replay's, where it is replayed).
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
    history: tuple[CemGeneration, ...]
    z: np.ndarray
    disturbance: Disturbance
    level: np.ndarray
    bound: str
    trace: Trace
    trace0: Trace
    noise: np.ndarray | None = None
    comparison: MethodComparison | None = None
    methods: dict[str, Realisation] = dataclasses.field(default_factory=dict)
    draws: dict[str, np.ndarray] = dataclasses.field(default_factory=dict)
    search: tuple[str, ...] = ("disturbance",)
    worst_search: float = math.nan

    @property
    def start_best(self) -> float:
        """The best score [m] of the search's starting point (history.csv's first generation)."""
        return float(self.history[0].best) if self.history else math.nan

    @property
    def stalled(self) -> bool:
        """Whether no generation of the search improved on its starting point (:func:`~.cem.stalled`)."""
        return search_stalled(self.history)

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
            "search": "+".join(self.search),
            "start_best": self.start_best,
            "stalled": self.stalled,
            **self._comparison_columns(),
        }

    def _comparison_columns(self) -> dict[str, Any]:
        c = self.comparison
        if c is None:
            return {}
        mc_max = self.mc.max
        eq = c.equal_budgets()
        cols: dict[str, Any] = {
            "worst_search": self.worst_search,
            "b_mc": c.b[0],
            "b_bias": c.b[1],
            "bias_best": c.bias_best,
            "ratio_bias": float(self.worst_found / c.bias_best) if c.bias_best > 0 else math.nan,
            "equal_sims": eq["sims"],
            "equal_wall_s": eq["wall_s"],
        }
        for m in c.methods():
            worst = self.methods[m].worst
            cols[f"{m}_worst"] = worst
            cols[f"{m}_search_worst"] = self.methods[m].search_worst
            cols[f"{m}_ratio_mc_max"] = float(worst / mc_max) if mc_max > 0 else math.nan
            cols[f"{m}_ratio_bias"] = float(worst / c.bias_best) if c.bias_best > 0 else math.nan
            cols[f"{m}_at_equal_sims"] = eq["at_sims"][m]
            cols[f"{m}_at_equal_wall"] = eq["at_wall"][m]
        for sm in c.summaries:
            p = f"{sm.method}_{sm.requirement}"
            cols.update(
                {
                    f"{sm.method}_median_best": sm.median_best,
                    f"{sm.method}_runs": sm.runs,
                    f"{sm.method}_budget": sm.budget,
                    f"{sm.method}_wall_s": sm.wall_s,
                    f"{p}_falsified": sm.falsified,
                    f"{p}_rate": sm.rate,
                    f"{p}_sims_median": sm.sims_median,
                    f"{p}_sims_ci_low": sm.sims_ci_low,
                    f"{p}_sims_ci_high": sm.sims_ci_high,
                }
            )
        return cols

    def run_rows(self) -> list[dict[str, Any]]:
        """The cell's rows of ``runs.csv`` (one per method and seed; none without a comparison)."""
        if self.comparison is None:
            return []
        return [
            {
                "cell": self.cell,
                "method": r.method,
                "seed": r.seed,
                "best": r.best,
                "sims": r.sims,
                "wall_s": r.wall_s,
                **{f"first_violation_{q}": v for q, v in zip(REQUIREMENTS, r.first_violation, strict=True)},
            }
            for r in self.comparison.runs
        ]

    def curve_rows(self) -> list[dict[str, Any]]:
        """The cell's rows of ``curves.csv``: each run's best so far against the budget spent."""
        if self.comparison is None:
            return []
        return [
            {
                "cell": self.cell,
                "method": r.method,
                "seed": r.seed,
                "sims": float(n),
                "best": float(v),
                "wall_s": float(w),
            }
            for r in self.comparison.runs
            for n, v, w in zip(r.curve_sims, r.curve_best, _walls(r), strict=True)
        ]

    def history_rows(self) -> list[dict[str, Any]]:
        """The cell's rows of ``history.csv``."""
        return [{"cell": self.cell, **dataclasses.asdict(h)} for h in self.history]

    def arrays(self) -> dict[str, np.ndarray]:
        """The content of ``worst_cellNNN.npz``."""
        return {
            "z": self.z,
            "t": self.trace.t,
            "e": self.trace.e,
            "delta": self.trace.delta,
            "X": self.trace.X,
            "p_ref": self.trace.p_ref,
            "e_random_vehicle": self.trace0.e,
            "delta_random_vehicle": self.trace0.delta,
            **disturbance_arrays(self.disturbance),
            "level": self.level,
            "bound": np.asarray(self.bound),
            "mc_ult": self.mc_ult,
            **self._realisation_arrays(),
        }

    def _realisation_arrays(self) -> dict[str, np.ndarray]:
        if self.comparison is None and self.noise is None:
            return {}
        out = {f"draw.{k}": v for k, v in self.draws.items()}
        out["worst_found"] = np.asarray(self.worst_found)
        if self.noise is not None:
            out["noise_unit"] = self.noise
        for m, r in self.methods.items():
            out.update({f"{m}.z": r.z, f"{m}.worst": np.asarray(r.worst)})
            if math.isfinite(r.search_worst):
                out[f"{m}.search_worst"] = np.asarray(r.search_worst)
            out.update({f"{m}.{k}": v for k, v in disturbance_arrays(r.disturbance).items()})
            if r.noise is not None:
                out[f"{m}.noise_unit"] = r.noise
        if self.comparison is not None:
            out["requirements"] = np.asarray(self.comparison.b)
            if self.comparison.bias_z is not None:
                out["bias_z"] = self.comparison.bias_z
                out["bias_best"] = np.asarray(self.comparison.bias_best)
        return out


def _walls(r: SearchRun) -> np.ndarray:
    """A run's wall time at each curve point [s] (NaN where it was not recorded)."""
    return np.full(len(r.curve_sims), math.nan) if r.curve_wall_s is None else r.curve_wall_s


def _unit(value: np.ndarray, level: np.ndarray) -> np.ndarray:
    """Disturbance values as fractions of the level (0 where the level is 0)."""
    return np.where(level > 0, value / np.where(level > 0, level, 1.0), 0.0)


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
    pb = make_worstcase_problem(cell, seed=s.seed, cell_index=i, vehicle=int(opts.vehicle))
    space = opts.space(s.duration)
    level = np.asarray(pb.level, float)
    fixed = Quantiles()
    n_fixed = int(opts.random_fixed)
    z_fixed = None
    noise_amp = np.asarray(cell.draws.noise, float)
    if n_fixed:
        keys = jax.vmap(partial(vehicle_key, s.seed, i))(jnp.arange(n_fixed))
        dval = np.asarray(draw_vehicles(keys, cell)[2].value, float)
        z_fixed = constant_params(space, _unit(dval, level))
        ult_f, _ = evaluate_candidates(pb, space.decode(jnp.asarray(z_fixed, dtype), pb.level))
        fixed = Quantiles.of(ult_f)
    joint = opts.joint(s.duration, noise_amp)
    own = np.asarray(draw_vehicles(vehicle_key(s.seed, i, int(opts.vehicle))[None], cell)[2].value[0], float)
    own_unit = _unit(own, level)
    best, history, comp = _search(pb, joint, opts, i, z_fixed, own_unit, mcq, progress)
    dist, noise = realisation_of(pb, joint, best)
    tr = trace_of(pb, dist, None if noise is None else noise[0])
    tr0 = worst_trace(pb, space, constant_params(space, own_unit[None])[0])  # its own Monte Carlo draw
    win = tr.t >= float(s.transient)
    methods = {} if comp is None else _method_realisations(pb, joint, comp, win)
    top = Realisation(
        z=best.best_z,
        disturbance=jax.tree.map(lambda a: np.asarray(a[0]), dist),
        noise=None if noise is None else np.asarray(noise[0]),
        worst=float(tr.e[win].max()),
        search_worst=float(best.best),
    )
    check_admissible(pb, space.bound, {"worst": top, **methods})
    replayed = comp is not None or best.held is not None
    return CellResult(
        cell=i,
        values=dict(values),
        label=cell_label(values, i),
        worst_found=top.worst if replayed else float(best.best),
        worst_trace_max=float(tr.e[win].max()),
        mc_vehicles=int(mc_ok.size),
        mc_diverged=int((~mc_ok).sum()),
        mc=mcq,
        mc_ult=np.asarray(mc["ult"]),
        fixed_random_n=n_fixed,
        fixed=fixed,
        evals=int(opts.population) * int(opts.generations),
        wall_s=time.perf_counter() - t0,
        history=history,
        z=best.best_z,
        disturbance=top.disturbance,
        level=level,
        bound=space.bound,
        trace=tr,
        trace0=tr0,
        noise=top.noise,
        worst_search=top.search_worst,
        comparison=comp,
        methods=methods,
        draws=_draws(pb),
        search=resolve_search(opts.search, noise_amp),
    )


def _search(
    pb: Any,
    joint: Any,
    opts: WorstCaseOptions,
    i: int,
    z_fixed: np.ndarray | None,
    own_unit: np.ndarray,
    mcq: Quantiles,
    progress: Callable[[int, int, float], None] | None,
) -> tuple[SearchRun, tuple[CemGeneration, ...], MethodComparison | None]:
    """Cell ``i``'s search over ``joint``: one search of ``opts.method`` (seeds = 0; the CEM seeded
    with the random constant draws ``z_fixed``, zero noise) or the method comparison; returns (the
    best run, the CEM history, the comparison or ``None``)."""
    seed = int(opts.search_seed) + 1000 * i
    if int(opts.seeds) == 0 and opts.method == "rollout":
        b = (REQUIREMENT_FACTOR * mcq.max,)
        r = rollout_run(pb, opts.adversary(), b=b, seed=seed, bound=joint.dist.bound, progress=_second_bar(progress))
        return r, (), None
    if int(opts.seeds) == 0:  # one CEM search (the noise part of the seeding draws is zero noise)
        init = None
        if opts.seeded and z_fixed is not None:
            init = np.concatenate([z_fixed, np.zeros((len(z_fixed), joint.dim - joint.dist.dim))], axis=1)
        callback = None if progress is None else _progress_callback(progress, int(opts.generations))
        res = cem(true_objective(pb, joint), joint.dim, opts.cem(), seed=seed, init_population=init, callback=callback)
        one = SearchRun("cem", seed, float(res.best_score), res.best_z, 0, (), np.zeros(0), np.zeros(0))
        return one, res.history, None
    b_mc = REQUIREMENT_FACTOR * mcq.max  # pre-registered requirement, fixed before the searches
    comp = compare_methods(pb, joint, opts, b_mc=b_mc, cell=i, own=own_unit, progress=progress)
    history = next((r.history for r in comp.runs if r.method == "cem"), ())
    return comp.best_run(), history, comp


def _method_realisations(pb: Any, joint: Any, comp: MethodComparison, win: np.ndarray) -> dict[str, Realisation]:
    """Each method's best over the seeds, replayed on the true loop (``win``: the window samples)."""
    methods = {}
    for m in comp.methods():
        best = comp.best_run(m)
        dm, nm = realisation_of(pb, joint, best)
        trm = trace_of(pb, dm, None if nm is None else nm[0])
        methods[m] = Realisation(
            z=best.best_z,
            disturbance=jax.tree.map(lambda a: np.asarray(a[0]), dm),
            noise=None if nm is None else np.asarray(nm[0]),
            worst=float(trm.e[win].max()),
            search_worst=float(best.best),
        )
    return methods


def _second_bar(progress: Callable[[int, int, float], None] | None) -> Callable[[float, float, float], None] | None:
    """The adversary's progress (simulated seconds) as the search's ``progress(step, steps, best)``."""
    if progress is None:
        return None
    # before the window there is no worst yet: NaN, not -inf
    return lambda t, T, best: progress(int(round(t)), int(round(T)), best if math.isfinite(best) else math.nan)


def cell_search(study: Study, opts: WorstCaseOptions, i: int) -> tuple[str, ...]:
    """What :func:`search_cell` searches in cell ``i`` of ``study`` (``opts.search``, or where it
    is unset the default of the cell's noise amplitudes, :func:`~.options.default_search`)."""
    cell = build_cell(study.cells()[i], study.settings)
    return resolve_search(opts.search, np.asarray(cell.draws.noise, float))


def _draws(pb: Any) -> dict[str, np.ndarray]:
    """The fixed vehicle's draws (start, noise key, plant, gains, fans) as named arrays."""
    leaves = jax.tree_util.tree_flatten_with_path((pb.X0, pb.noise_key, pb.vehicle, pb.gains, pb.actuator))[0]
    return {jax.tree_util.keystr(path): np.asarray(v) for path, v in leaves}


def _progress_callback(
    progress: Callable[[int, int, float], None], generations: int
) -> Callable[[int, np.ndarray, np.ndarray], None]:
    best = [-math.inf]

    def callback(g: int, z: np.ndarray, scores: np.ndarray) -> None:
        best[0] = max(best[0], float(np.max(scores)))
        progress(g, generations, best[0])

    return callback


def cell_label(values: Mapping[str, Any], i: int) -> str:
    """The label of cell ``i`` in the figures: its swept values (``name = value, ...``), or ``cell I``."""
    return ", ".join(f"{k} = {v}" for k, v in values.items()) or f"cell {i}"


def run_worst_case(
    study: Study,
    opts: WorstCaseOptions,
    chosen: Sequence[int],
    *,
    done: Callable[[CellResult], Any] | None = None,
    log: Callable[[str], None] | None = None,
    progress: Callable[[int, int, int, float], None] | None = None,
) -> list[CellResult]:
    """The ``worst-case`` command's work: :func:`search_cell` for each of the cells ``chosen``
    of ``study``.  ``done(result)`` is called as each cell is done (the run folder writes its npz
    file then); ``log`` gets one line per cell; ``progress(cell, generation, generations, best)``
    one call per generation."""
    results = []
    for i in chosen:
        r = search_cell(study, opts, i, progress=None if progress is None else partial(progress, i))
        if done is not None:
            done(r)
        results.append(r)
        if log is not None:
            log(
                f"cell {i}: worst {r.worst_found:.4f} m vs MC max {r.mc.max:.4f} m, fixed-noise random max "
                f"{r.fixed.max:.4f} m ({r.wall_s:.1f} s)"
            )
    return results


def npz_name(i: int) -> str:
    """The name of cell ``i``'s arrays in a worst-case run folder."""
    return f"worst_cell{i:03d}.npz"


def worstcase_run(path: str | Path) -> Run:
    """The worst-case run folder ``path`` read back (:func:`~hovercraft_jax.study.run_folder.load_run`);
    :class:`RunFolderError` in one line for a folder of another kind or none."""
    run = load_run(path)
    if run.kind != "worst-case":
        raise RunFolderError(
            f"{path}: a {run.kind} run folder; allowed is the --out folder of hovercraft-mc worst-case"
        )
    return run


def stored_study(run: Run) -> tuple[Study, WorstCaseOptions]:
    """The study and the resolved ``[worstcase]`` options a worst-case run folder's ``study.toml`` holds."""
    if STUDY_FILE not in run.files:
        raise RunFolderError(
            f"{run.path / STUDY_FILE}: no such file; allowed is the --out folder of hovercraft-mc worst-case"
        )
    # the folder's own resolved file: its [worstcase] table is the search's, nothing else to check
    path = str(run.path / STUDY_FILE)
    data = read_toml(run.path / STUDY_FILE)
    return parse_study(data, path), worstcase_options(path, data.get("worstcase", {}), quick=False)


def read_worstcase_rows(out: str | Path) -> list[dict[str, str]]:
    """The rows of ``out/worstcase.csv`` as this module writes them (column -> text); a missing or
    unreadable file, or a folder of another kind, raises ``ValueError``
    (:class:`RunFolderError`) in one line."""
    return worstcase_run(out).table("worstcase.csv")
