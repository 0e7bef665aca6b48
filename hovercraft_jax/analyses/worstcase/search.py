"""Worst-case search (falsification): the admissible disturbance that maximises the
ultimate error of one sweep cell.

The disturbance is the ``parametric`` model of :mod:`hovercraft_jax.disturbances`
(K piecewise-constant values per component, a constant, M sinusoids; the total is
clipped so that ``|delta_i(t)| <= level_i`` at every t, or the planar part kept in the
disk of the planar level with ``bound = "disk"``).  A search vector ``z`` in R^D maps
to it by :meth:`SearchSpace.decode` (no constraint on ``z``: admissibility is built
into the model).  The search is the cross-entropy method (:func:`cem`): one vmapped
batch of closed-loop runs per generation, each carrying only a streaming max of
``||e||`` over the metric window (:func:`evaluate`).

What is fixed (:func:`make_problem`): the cell's nominal reference, run settings and
noise amplitude, and one vehicle's draws from the cell's Monte Carlo (default vehicle
0: its plant, gains, fan errors, initial state and noise realisation, exactly as
:func:`hovercraft_jax.montecarlo.draw_vehicles` draws them).  Only the disturbance is
searched.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from ...core.disturbances import Disturbance, parametric_disturbance
from ...core.keys import stream, vehicle_key
from ...core.params import Gains, VehicleParams
from ...core.plant import Actuator
from ...core.reference import wrap
from ...core.simulate import Scenario, initial_state, scenario_axes, simulate_batch, step
from ...mc import Cell, draw_actuators, draw_vehicles

__all__ = [
    "SearchSpace",
    "Problem",
    "make_problem",
    "evaluate",
    "cem",
    "CEMResult",
    "constant_params",
    "worst_trace",
    "scan_constant",
    "run_worst_case",
]


@dataclass(frozen=True)
class SearchSpace:
    """Layout of a search vector ``z`` (length :attr:`dim`):
    ``pieces (3K) | value (3) | amp (3M) | freq (3M) | phase (3M)``.

    pieces, value, amp are used raw (the model clips the sum to [-1, 1]); freq =
    f_min + (f_max - f_min) sigmoid(z) [Hz]; phase = pi z [rad].  The K pieces split
    ``span`` seconds (the run's duration) evenly.
    """

    pieces: int = 16
    sinusoids: int = 2
    span: float = 80.0
    f_min: float = 0.0
    f_max: float = 0.5
    bound: str = "disk"

    def __post_init__(self) -> None:
        if self.pieces < 1:
            raise ValueError(f"pieces: got {self.pieces!r}; allowed is an integer >= 1")
        if self.sinusoids < 0:
            raise ValueError(f"sinusoids: got {self.sinusoids!r}; allowed is an integer >= 0")
        if not (0 <= self.f_min <= self.f_max):
            raise ValueError(f"f_min, f_max: got {self.f_min!r}, {self.f_max!r}; allowed is 0 <= f_min <= f_max")
        if self.bound not in ("box", "disk"):
            raise ValueError(f"bound: got {self.bound!r}; allowed: box, disk")

    @property
    def dim(self) -> int:
        return 3 * self.pieces + 3 + 9 * self.sinusoids

    def decode(self, z: Any, level: Any) -> Disturbance:
        """The ``parametric`` disturbances of a batch ``z`` (P, D) for level (3,) (batched on axis 0)."""
        z = jnp.asarray(z)
        dtype = z.dtype
        P = z.shape[0]
        K, M = self.pieces, self.sinusoids
        o = 0
        pieces = z[:, o : o + 3 * K].reshape(P, 3, K)
        o += 3 * K
        value = z[:, o : o + 3]
        o += 3
        amp = z[:, o : o + 3 * M].reshape(P, 3, M)
        o += 3 * M
        freq = self.f_min + (self.f_max - self.f_min) * jax.nn.sigmoid(z[:, o : o + 3 * M].reshape(P, 3, M))
        o += 3 * M
        phase = jnp.pi * z[:, o : o + 3 * M].reshape(P, 3, M)
        lv = jnp.broadcast_to(jnp.asarray(level, dtype), (P, 3))
        return parametric_disturbance(
            lv,
            pieces=pieces,
            value=value,
            amp=amp,
            freq=freq,
            phase=phase,
            hold=jnp.full((P,), self.span / K, dtype),
            bound=self.bound,
            dtype=dtype,
        )


def constant_params(space: SearchSpace, unit: Any) -> np.ndarray:
    """Search vectors of constant disturbances ``level * unit`` (unit (P, 3), |unit_i| <= 1)."""
    unit = np.asarray(unit, float)
    z = np.zeros((unit.shape[0], space.dim))
    z[:, 3 * space.pieces : 3 * space.pieces + 3] = unit
    return z


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Problem:
    """One cell and one vehicle's fixed draws (see module docstring).

    cell; X0 (6,); noise_key: raw key data of the vehicle's noise stream; vehicle,
    gains: its plant and gains; actuator: its fans (``None``: ideal); level (3,): the
    cell's disturbance level; noise (6,): noise amplitudes (zeros: noise-free).
    """

    cell: Cell
    X0: Any
    noise_key: Any
    vehicle: VehicleParams
    gains: Gains
    actuator: Actuator | None
    level: Any
    noise: Any


def make_problem(cell: Cell, *, seed: int, cell_index: int, vehicle: int = 0, noise: bool = True) -> Problem:
    """The problem of vehicle ``vehicle`` of cell ``cell_index`` (its Monte Carlo draws);
    ``noise=False`` sets the measurement noise to zero."""
    dtype = jnp.result_type(float)
    key = vehicle_key(seed, cell_index, vehicle)
    veh, gains, _, X0 = draw_vehicles(key[None], cell)
    act = draw_actuators(key[None], cell)
    first = partial(jax.tree.map, lambda a: a[0])
    amp = jnp.asarray(cell.draws.noise, dtype)
    return Problem(
        cell=cell,
        X0=X0[0],
        noise_key=jax.random.key_data(stream(key, "noise")),
        vehicle=first(veh),
        gains=first(gains),
        actuator=None if act is None else first(act),
        level=jnp.asarray(cell.draws.dist_level, dtype),
        noise=amp if noise else jnp.zeros_like(amp),
    )


def _broadcast(tree: Any, n: int) -> Any:
    return jax.tree.map(lambda a: jnp.broadcast_to(jnp.asarray(a), (n,) + jnp.shape(a)), tree)


def _scenario(pb: Problem, dist: Disturbance, n: int) -> Scenario:
    c = pb.cell
    return Scenario(
        vehicle=_broadcast(pb.vehicle, n),
        model=c.vehicle,
        gains=_broadcast(pb.gains, n),
        reference=c.reference,
        run=c.run,
        noise=pb.noise,
        disturbance=dist,
        actuator=None if pb.actuator is None else _broadcast(pb.actuator, n),
    )


@partial(jax.jit, static_argnames=("n_samples",))
def _evaluate(pb: Problem, dist: Disturbance, n_samples: int) -> tuple[jax.Array, jax.Array]:
    dtype = jnp.result_type(float)
    n = dist.level.shape[0]
    sc = _scenario(pb, dist, n)
    key = jax.random.wrap_key_data(pb.noise_key)
    vstep = jax.vmap(step, in_axes=(None, 0, None, scenario_axes()))
    Ts = jnp.asarray(pb.cell.run.Ts, dtype)
    transient = jnp.asarray(pb.cell.transient, dtype)
    cap = jnp.asarray(pb.cell.cap, dtype)
    states = jax.vmap(lambda _: initial_state(pb.X0, dtype))(jnp.arange(n))

    def body(carry: Any, k: jax.Array) -> tuple[Any, None]:
        state, ult, div = carry
        new, out = vstep(key, state, k, sc)
        t = k.astype(dtype) * Ts
        e = jnp.sqrt(jnp.sum((out.X[:, :2] - out.p_ref) ** 2, axis=-1))
        bad = ~jnp.all(jnp.isfinite(new.X), axis=-1) | ~jnp.isfinite(e) | (e > cap)
        div = div | bad
        ult = jnp.where(div, cap, jnp.where(t >= transient, jnp.maximum(ult, e), ult))
        keep = ~div
        state = jax.tree.map(lambda a, b: jnp.where(keep.reshape(keep.shape + (1,) * (a.ndim - 1)), a, b), new, state)
        return (state, ult, div), None

    init = (states, jnp.zeros((n,), dtype), jnp.zeros((n,), jnp.bool_))
    (_, ult, div), _ = jax.lax.scan(body, init, jnp.arange(n_samples))
    return ult, div


def evaluate(pb: Problem, dist: Disturbance) -> tuple[np.ndarray, np.ndarray]:
    """Ultimate error (max ||e|| over ``[transient, duration)``) [m] and divergence flag of
    each member of a batch of disturbances; a diverged run scores the cell's cap."""
    ult, div = _evaluate(pb, dist, pb.cell.run.n_samples())
    return np.asarray(ult), np.asarray(div)


@dataclass
class CEMResult:
    """best_z (D,), best_score [m]; history: per generation dict with ``best`` (best so
    far), ``gen_max``, ``gen_p50``, ``gen_p99``, ``sigma`` (mean search std), ``evals``."""

    best_z: np.ndarray
    best_score: float
    history: list[dict[str, float]]


def cem(
    score: Callable[[np.ndarray], np.ndarray],
    dim: int,
    *,
    population: int = 128,
    generations: int = 20,
    elite_frac: float = 0.1,
    sigma0: float = 1.0,
    smoothing: float = 0.7,
    sigma_min: float = 0.05,
    seed: int = 0,
    mean0: Any = None,
    init_population: Any = None,
    callback: Callable[[int, np.ndarray, np.ndarray], None] | None = None,
) -> CEMResult:
    """Cross-entropy maximisation of ``score`` (a batch (P, D) -> (P,) function).

    Each generation samples ``population`` vectors from a diagonal Gaussian (the best
    vector so far replaces member 0 from the second generation on: elitism), scores
    them in one batch, and moves the mean and std toward those of the top
    ``elite_frac`` (``smoothing`` of the way; the std floored at ``sigma_min``).
    ``init_population`` (N, D), if given, is scored first as generation 0 (e.g. the
    Monte Carlo's random draws): its best member seeds the elitism only (the search
    distribution still starts at ``mean0``, ``sigma0``), so the result is never worse
    than that random sampling.  ``callback(generation, z, scores)`` sees every population.
    """
    if population < 2 or generations < 1:
        raise ValueError("cem: allowed is population >= 2 and generations >= 1")
    rng = np.random.default_rng(seed)
    mean = np.zeros(dim) if mean0 is None else np.asarray(mean0, float).copy()
    sigma = np.full(dim, float(sigma0))
    n_elite = max(2, int(round(elite_frac * population)))
    best_z, best = mean.copy(), -np.inf
    history = []
    g0 = 0
    if init_population is not None:
        z = np.asarray(init_population, float)
        s = np.asarray(score(z), float)
        if callback is not None:
            callback(0, z, s)
        j = int(np.argmax(s))
        best, best_z = float(s[j]), z[j].copy()
        history.append(
            {
                "generation": 0,
                "best": best,
                "gen_max": float(s.max()),
                "gen_p50": float(np.median(s)),
                "gen_p99": float(np.quantile(s, 0.99)),
                "sigma": float(sigma.mean()),
                "evals": len(z),
            }
        )
        g0 = 1
    for g in range(g0, g0 + generations):
        z = mean + sigma * rng.standard_normal((population, dim))
        if g > 0:
            z[0] = best_z
        s = np.asarray(score(z), float)
        if callback is not None:
            callback(g, z, s)
        order = np.argsort(-s)
        if s[order[0]] > best:
            best, best_z = float(s[order[0]]), z[order[0]].copy()
        elite = z[order[:n_elite]]
        mean = smoothing * elite.mean(axis=0) + (1 - smoothing) * mean
        sigma = np.maximum(smoothing * elite.std(axis=0) + (1 - smoothing) * sigma, sigma_min)
        history.append(
            {
                "generation": g,
                "best": best,
                "gen_max": float(s.max()),
                "gen_p50": float(np.median(s)),
                "gen_p99": float(np.quantile(s, 0.99)),
                "sigma": float(sigma.mean()),
                "evals": (history[-1]["evals"] if history else 0) + population,
            }
        )
    return CEMResult(best_z=best_z, best_score=best, history=history)


def scan_constant(
    pb: Problem, space: SearchSpace, n_dir: int = 72, yaw: Any = (-1.0, 0.0, 1.0)
) -> tuple[float, np.ndarray]:
    """Worst constant disturbance of the largest planar magnitude by a scan over the
    direction (``n_dir`` angles) and the yaw values ``yaw`` (fractions of the yaw level);
    returns (its ultimate error, its unit (3,))."""
    ang = np.arange(n_dir) * 2 * np.pi / n_dir
    units = np.asarray([[np.cos(a), np.sin(a), w] for w in yaw for a in ang])
    if space.bound == "box":  # the box's largest push in a direction reaches its edge
        units[:, :2] = units[:, :2] / np.max(np.abs(units[:, :2]), axis=1, keepdims=True)
    dtype = jnp.result_type(float)
    ult, _ = evaluate(pb, space.decode(jnp.asarray(constant_params(space, units), dtype), pb.level))
    j = int(np.argmax(ult))
    return float(ult[j]), units[j]


def worst_trace(pb: Problem, space: SearchSpace, z: Any) -> dict[str, np.ndarray]:
    """Full run of one search vector: ``t``, ``e`` = ||e(t)|| [m], ``delta`` (samples, 3)
    (the disturbance at each sample time), ``X`` (samples, 6), ``p_ref`` (samples, 2)."""
    from ...core.disturbances import disturbance_fn

    dtype = jnp.result_type(float)
    dist = space.decode(jnp.asarray(np.asarray(z)[None], dtype), pb.level)
    sc = _scenario(pb, dist, 1)
    key = jax.random.wrap_key_data(pb.noise_key)
    rec = simulate_batch(key[None], jnp.asarray(pb.X0, dtype)[None], sc)
    t = np.asarray(rec.t[0])
    one = jax.tree.map(lambda a: a[0], dist)
    delta = np.asarray(jax.vmap(lambda tt: disturbance_fn(one, tt)(tt))(jnp.asarray(t, dtype)))
    X = np.asarray(rec.X[0])
    pr = np.asarray(rec.p_ref[0])
    th = np.asarray(wrap(rec.X[0, :, 2] - rec.theta_d[0]))
    return {
        "t": t,
        "e": np.hypot(X[:, 0] - pr[:, 0], X[:, 1] - pr[:, 1]),
        "delta": delta,
        "X": X,
        "p_ref": pr,
        "theta_err": th,
    }


def _quantiles(ult: np.ndarray) -> dict[str, float]:
    u = np.asarray(ult, float)
    return {"p50": float(np.quantile(u, 0.5)), "p99": float(np.quantile(u, 0.99)), "max": float(u.max())}


def run_worst_case(
    study: Any,
    opts: dict[str, Any],
    chosen: list[int],
    out: Any,
    *,
    figures: bool = True,
    log: Callable[[str], None] | None = None,
) -> tuple[list[dict[str, Any]], list[dict[str, Any]], list[Any]]:
    """The ``worst-case`` command's work (see :mod:`hovercraft_jax.cli.worst_case`) for the
    cells ``chosen`` of ``study``: per cell the random Monte Carlo (all the study's
    vehicles, :func:`hovercraft_jax.sweep.run_cell_config`), ``opts["random_fixed"]``
    random constant draws with the fixed vehicle's noise and start, and the CEM search.
    Writes ``worst_cellNNN.npz`` and the figures into ``out``; returns (rows, history, written)."""
    from pathlib import Path

    from ...mc import draw_vehicles as _draw
    from ...study.build import build_cell
    from ...study.sweep import run_cell_config
    from ...util.io import atomic_write_bytes

    out = Path(out)
    log = log or (lambda s: None)
    dtype = jnp.result_type(float)
    s = study.settings
    cells = study.cells()
    values = study.cell_values()
    rows, history, written, per_cell = [], [], [], {}
    for i in chosen:
        cfg = cells[i]
        cell = build_cell(cfg, s)
        t0 = time.perf_counter()
        mc = run_cell_config(study, i, cfg)
        mc_ok = ~np.asarray(mc["diverged"], bool)
        mcq = (
            _quantiles(np.asarray(mc["ult"])[mc_ok])
            if mc_ok.any()
            else {"p50": math.nan, "p99": math.nan, "max": math.nan}
        )
        pb = make_problem(cell, seed=s.seed, cell_index=i, vehicle=int(opts["vehicle"]))
        space = SearchSpace(
            pieces=int(opts["pieces"]),
            sinusoids=int(opts["sinusoids"]),
            span=float(s.duration),
            f_min=float(opts["f_min"]),
            f_max=float(opts["f_max"]),
            bound=opts["bound"],
        )
        level = np.asarray(pb.level, float)
        fixed = {"p50": math.nan, "p99": math.nan, "max": math.nan}
        n_fixed = int(opts["random_fixed"])
        z_fixed = None
        if n_fixed:
            keys = jax.vmap(lambda j: vehicle_key(s.seed, i, j))(jnp.arange(n_fixed))
            dval = np.asarray(_draw(keys, cell)[2].value, float)
            unit = np.where(level > 0, dval / np.where(level > 0, level, 1.0), 0.0)
            z_fixed = constant_params(space, unit)
            ult_f, _ = evaluate(pb, space.decode(jnp.asarray(z_fixed, dtype), pb.level))
            fixed = _quantiles(ult_f)

        def score(z: np.ndarray) -> np.ndarray:
            return evaluate(pb, space.decode(jnp.asarray(z, dtype), pb.level))[0]

        res = cem(
            score,
            space.dim,
            population=int(opts["population"]),
            generations=int(opts["generations"]),
            elite_frac=float(opts["elite_frac"]),
            sigma0=float(opts["sigma0"]),
            seed=int(opts["search_seed"]) + 1000 * i,
            init_population=z_fixed if opts.get("seeded", True) and z_fixed is not None else None,
        )
        tr = worst_trace(pb, space, res.best_z)
        own = np.asarray(_draw(vehicle_key(s.seed, i, int(opts["vehicle"]))[None], cell)[2].value[0], float)
        own_unit = np.where(level > 0, own / np.where(level > 0, level, 1.0), 0.0)
        tr0 = worst_trace(pb, space, constant_params(space, own_unit[None])[0])  # its own Monte Carlo draw
        dist = space.decode(jnp.asarray(res.best_z[None], dtype), pb.level)
        arrays = {
            "z": res.best_z,
            "t": tr["t"],
            "e": tr["e"],
            "delta": tr["delta"],
            "X": tr["X"],
            "p_ref": tr["p_ref"],
            "e_random_vehicle": tr0["e"],
            "delta_random_vehicle": tr0["delta"],
            "pieces": np.asarray(dist.pieces[0]),
            "value": np.asarray(dist.value[0]),
            "amp": np.asarray(dist.amp[0]),
            "freq": np.asarray(dist.freq[0]),
            "phase": np.asarray(dist.phase[0]),
            "level": level,
            "hold": np.asarray(dist.hold[0]),
            "bound": np.asarray(space.bound),
            "mc_ult": np.asarray(mc["ult"]),
        }
        import io as _io

        buf = _io.BytesIO()
        np.savez_compressed(buf, **arrays)
        atomic_write_bytes(out / f"worst_cell{i:03d}.npz", buf.getvalue())
        written.append(out / f"worst_cell{i:03d}.npz")
        transient = float(s.transient)
        win = tr["t"] >= transient
        row = {
            "cell": i,
            **{k: v for k, v in values[i].items()},
            "worst_found": float(res.best_score),
            "worst_trace_max": float(tr["e"][win].max()),
            "mc_vehicles": int(mc_ok.size),
            "mc_diverged": int((~mc_ok).sum()),
            "mc_p50": mcq["p50"],
            "mc_p99": mcq["p99"],
            "mc_max": mcq["max"],
            "fixed_random_n": n_fixed,
            "fixed_random_p50": fixed["p50"],
            "fixed_random_p99": fixed["p99"],
            "fixed_random_max": fixed["max"],
            "ratio_mc_max": float(res.best_score / mcq["max"]) if mcq["max"] > 0 else math.nan,
            "ratio_fixed_max": float(res.best_score / fixed["max"]) if fixed["max"] > 0 else math.nan,
            "evals": int(opts["population"]) * int(opts["generations"]),
            "wall_s": time.perf_counter() - t0,
        }
        rows.append(row)
        for h in res.history:
            history.append({"cell": i, **h})
        per_cell[i] = {
            "history": res.history,
            "mc": mcq,
            "fixed": fixed,
            "trace": tr,
            "trace0": tr0,
            "label": ", ".join(f"{k} = {v}" for k, v in values[i].items()) or f"cell {i}",
        }
        log(
            f"cell {i}: worst {res.best_score:.4f} m vs MC max {mcq['max']:.4f} m, fixed-noise random max "
            f"{fixed['max']:.4f} m ({row['wall_s']:.1f} s)"
        )
    if figures and per_cell:
        from ...figures.worstcase import worstcase_figures

        written += worstcase_figures(per_cell, out, name=s.name, transient=float(s.transient))
    return rows, history, written
