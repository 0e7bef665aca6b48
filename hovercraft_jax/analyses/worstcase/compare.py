"""Falsification methods (does a search find what random sampling misses?): random search, the
cross-entropy method, projected gradient ascent on the smoothed surrogate loop refined by the
cross-entropy method on the true loop (these three at equal simulation budgets, over the
parametrised realisations of :mod:`.space`), and the receding-horizon adversary of
:mod:`.adversary` (a per-sample realisation; its budget is its own, counted in the same units);
ARCH-COMP-style statistics, and every run's best so far against the budget and the wall time.

Budget: every true-loop simulation of one member counts 1; one surrogate gradient of one
member counts :data:`GRAD_COST` (measured: a gradient through the 80 s scan cost 18.1x a
true-loop simulation on the 2-core CPU, 154 ms vs 8.5 ms per member); the adversary's every
simulated sample of every candidate counts ``1 / samples``.

Requirements (fixed in code before the full searches ran): ``||e(t)|| <= b`` for every
window sample ``t >= transient``, with ``b`` = ``b_mc``: ``REQUIREMENT_FACTOR x`` the cell's
random Monte Carlo maximum (all its vehicles), and ``b_bias``: the best constant-bias
adversary's error (computed before the searches; falsifying it = beating the naive
adversary).  A run *falsifies* a requirement once one of its simulations exceeds ``b``;
"simulations to the first violation" counts the budget spent up to and including that
simulation.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from ...mc.stats import bootstrap_median_ci, rng_from_seed
from .adversary import AdversarySettings, adversary
from .cem import CemGeneration, CemSettings, cem
from .methods import METHODS, VECTOR_METHODS, GradientSettings
from .options import WorstCaseOptions
from .problem import Problem, evaluate_candidates, smooth_objective
from .space import JointSpace, bias_params, decode_joint

__all__ = [
    "METHODS",
    "GRAD_COST",
    "REQUIREMENT_FACTOR",
    "REQUIREMENTS",
    "GradientSettings",
    "SearchRun",
    "MethodSummary",
    "Budget",
    "surrogate_gradient",
    "gradient_ascent",
    "run_method",
    "summarise",
    "true_objective",
    "bias_patterns",
    "bias_baseline",
    "MethodComparison",
    "compare_methods",
    "best_at",
]

#: simulations charged for one surrogate gradient of one member (measured, module docstring)
GRAD_COST = 18
#: the requirement b_mc = REQUIREMENT_FACTOR x the random Monte Carlo max (pre-registered)
REQUIREMENT_FACTOR = 1.5
#: the requirements, in report order (module docstring)
REQUIREMENTS = ("b_mc", "b_bias")


@dataclass(frozen=True)
class SearchRun:
    """One method's run with one seed: ``best`` [m] its best true-loop score and ``best_z`` its
    vector; ``sims`` the budget it spent; ``first_violation`` per requirement the budget spent
    up to the first simulation above its ``b`` (NaN: none); ``curve_sims``, ``curve_best``:
    best so far vs budget; ``history``: its CEM generations (if any); ``wall_s`` [s] the run's
    wall time and ``curve_wall_s`` [s] the wall time at each curve point; ``noise_unit``
    (samples, 6), ``held`` (samples, 3): the per-sample realisation of a ``rollout`` run
    (``best_z`` is then empty)."""

    method: str
    seed: int
    best: float
    best_z: np.ndarray
    sims: float
    first_violation: tuple[float, ...]
    curve_sims: np.ndarray
    curve_best: np.ndarray
    history: tuple[CemGeneration, ...] = ()
    wall_s: float = math.nan
    curve_wall_s: np.ndarray | None = None
    noise_unit: np.ndarray | None = None
    held: np.ndarray | None = None

    def falsified(self, k: int = 0) -> bool:
        """Whether the run found a violation of requirement ``k``."""
        return not math.isnan(self.first_violation[k])


class Budget:
    """Counts the budget of one run and records its best, its first violation of each level of
    ``b`` and its best-so-far curve; :meth:`score` is the true-loop objective (P, D) -> (P,) [m]."""

    def __init__(self, objective: Callable[[np.ndarray], np.ndarray], b: Any) -> None:
        self.objective = objective
        self.b = tuple(float(x) for x in np.atleast_1d(b))
        self.sims = 0
        self.first_violation = [math.nan] * len(self.b)
        self.best = -math.inf
        self.best_z: np.ndarray | None = None
        self.curve: list[tuple[int, float]] = []
        self.walls: list[float] = []
        self.t0 = time.perf_counter()

    def charge(self, sims: int) -> None:
        """Add ``sims`` to the budget spent (the surrogate gradients)."""
        self.sims += int(sims)

    def score(self, z: np.ndarray) -> np.ndarray:
        z = np.asarray(z, float)
        s = np.asarray(self.objective(z), float)
        for k, b in enumerate(self.b):
            over = np.flatnonzero(s > b)
            if math.isnan(self.first_violation[k]) and over.size:
                self.first_violation[k] = float(self.sims + over[0] + 1)
        j = int(np.argmax(s))
        if s[j] > self.best:
            self.best, self.best_z = float(s[j]), z[j].copy()
        self.sims += len(z)
        self.curve.append((self.sims, self.best))
        self.walls.append(time.perf_counter() - self.t0)
        return s

    def run(self, method: str, seed: int, history: tuple[CemGeneration, ...] = ()) -> SearchRun:
        """The record of this run."""
        assert self.best_z is not None
        c = np.asarray(self.curve, float).reshape(-1, 2)
        return SearchRun(
            method=method,
            seed=seed,
            best=self.best,
            best_z=self.best_z,
            sims=self.sims,
            first_violation=tuple(self.first_violation),
            curve_sims=c[:, 0].astype(int),
            curve_best=c[:, 1],
            history=history,
            wall_s=time.perf_counter() - self.t0,
            curve_wall_s=np.asarray(self.walls, float),
        )


@partial(jax.jit, static_argnames=("space", "n_samples"))
def _surrogate_value_and_grad(
    pb: Problem, z: jax.Array, width: jax.Array, temperature: jax.Array, space: JointSpace, n_samples: int
) -> tuple[jax.Array, jax.Array]:
    def total(zz: jax.Array) -> tuple[jax.Array, jax.Array]:
        dist, noise = space.decode(zz, pb.level, n_samples, pb.cell.run.Ts)
        v = smooth_objective(pb, dist, noise, width, temperature, n_samples)
        return jnp.sum(v), v

    g, v = jax.grad(total, has_aux=True)(z)
    return v, g


def surrogate_gradient(
    pb: Problem, space: JointSpace, z: Any, *, width: float, temperature: float
) -> tuple[np.ndarray, np.ndarray]:
    """The surrogate objective (:func:`~.problem.smooth_objective`) of a batch ``z`` (P, D) [m]
    and its gradient (P, D) with respect to z (the noise must be searched)."""
    if space.noise is None:
        raise ValueError("surrogate_gradient: allowed is a space that searches the noise")
    dtype = jnp.result_type(float)
    v, g = _surrogate_value_and_grad(
        pb,
        jnp.asarray(z, dtype),
        jnp.asarray(width, dtype),
        jnp.asarray(temperature, dtype),
        space,
        pb.cell.run.n_samples(),
    )
    return np.asarray(v, float), np.asarray(g, float)


def gradient_ascent(
    pb: Problem,
    space: JointSpace,
    z0: np.ndarray,
    gs: GradientSettings,
    *,
    on_iterate: Callable[[np.ndarray], Any] | None = None,
    on_gradient: Callable[[int], None] | None = None,
) -> np.ndarray:
    """Projected gradient ascent (Adam, ``gs``) of the surrogate from ``z0`` (S, D); after each
    step the amplitude entries (:meth:`JointSpace.bounded`) are clipped to [-1, 1] (the
    admissible box; the model clips their sum as well) and ``on_iterate(z)`` sees the iterates
    (``on_gradient(S)`` is told of each batch of gradients).  Returns the last iterates."""
    z = np.array(z0, float)
    box = space.bounded()
    z[:, box] = np.clip(z[:, box], -1.0, 1.0)
    m, v = np.zeros_like(z), np.zeros_like(z)
    b1, b2 = 0.9, 0.999
    for i in range(gs.steps):
        frac = i / max(gs.steps - 1, 1)
        width = gs.width0 * (gs.width_min / gs.width0) ** frac  # annealed towards width_min
        _, g = surrogate_gradient(pb, space, z, width=width, temperature=gs.temperature)
        if on_gradient is not None:
            on_gradient(len(z))
        g = np.where(np.isfinite(g), g, 0.0)
        m = b1 * m + (1 - b1) * g
        v = b2 * v + (1 - b2) * g * g
        mh, vh = m / (1 - b1 ** (i + 1)), v / (1 - b2 ** (i + 1))
        z = z + gs.lr * mh / (np.sqrt(vh) + 1e-8)  # ascent
        z[:, box] = np.clip(z[:, box], -1.0, 1.0)  # projection
        if on_iterate is not None:
            on_iterate(z)
    return z


def true_objective(pb: Problem, space: JointSpace) -> Callable[[np.ndarray], np.ndarray]:
    """The true loop's ultimate error (P,) [m] of a batch of search vectors (P, D)."""
    dtype = jnp.result_type(float)
    n, Ts = pb.cell.run.n_samples(), pb.cell.run.Ts

    def score(z: np.ndarray) -> np.ndarray:
        dist, noise = decode_joint(space, jnp.asarray(z, dtype), pb.level, n, Ts)
        return evaluate_candidates(pb, dist, noise)[0]

    return score


def run_method(
    method: str,
    pb: Problem,
    space: JointSpace,
    *,
    b: Any,
    seed: int,
    gs: GradientSettings,
    search: CemSettings | None = None,
    adv: AdversarySettings | None = None,
    **fields: Any,
) -> SearchRun:
    """One run of ``method`` (:data:`METHODS`) with budget ``population x generations`` of
    ``search`` (``None``: :class:`~.cem.CemSettings`' defaults; ``rollout``: the adversary with
    settings ``adv``, its own budget, :func:`rollout_run`): ``random``: that many vectors
    ~ N(0, sigma0^2) (the CEM's first distribution), in batches of ``population``; ``cem``: the
    cross-entropy method; ``grad_cem``: ``gs.starts`` random starts, ``gs.steps`` projected
    gradient steps on the surrogate (each iterate scored on the true loop), then the CEM on the
    true loop seeded with the best iterate (mean = it, std ``gs.refine_sigma0``) for the
    generations the remaining budget pays.  ``fields``: settings of ``search`` by name
    (``population=...``, the call form before :class:`~.cem.CemSettings`)."""
    if method == "rollout":
        return rollout_run(pb, adv or AdversarySettings(), b=b, seed=seed, bound=space.dist.bound)
    s = dataclasses.replace(search or CemSettings(), **fields)
    total = s.population * s.generations
    bud = Budget(true_objective(pb, space), b)
    rng = np.random.default_rng(seed)
    history: tuple[CemGeneration, ...] = ()
    assert method in VECTOR_METHODS or method not in METHODS
    if method == "random":
        for _ in range(s.generations):
            bud.score(s.sigma0 * rng.standard_normal((s.population, space.dim)))
    elif method == "cem":
        history = cem(bud.score, space.dim, s, seed=seed).history
    elif method == "grad_cem":
        z0 = s.sigma0 * rng.standard_normal((gs.starts, space.dim))
        gradient_ascent(pb, space, z0, gs, on_iterate=bud.score, on_gradient=lambda n: bud.charge(n * GRAD_COST))
        assert bud.best_z is not None
        start = bud.best_z.copy()
        left = (total - bud.sims - 1) // s.population
        if left >= 1:
            refine = dataclasses.replace(s, generations=left, sigma0=gs.refine_sigma0)
            history = cem(bud.score, space.dim, refine, seed=seed, mean0=start, init_population=start[None]).history
    else:
        raise ValueError(f"method: got {method!r}; allowed: {', '.join(METHODS)}")
    return bud.run(method, seed, history)


def rollout_run(
    pb: Problem,
    adv: AdversarySettings,
    *,
    b: Any,
    seed: int,
    bound: str,
    progress: Callable[[float, float, float], None] | None = None,
) -> SearchRun:
    """One run of the receding-horizon adversary (:func:`~.adversary.adversary`) as a
    :class:`SearchRun`: its best is the window max of ``||e||`` of the loop it advanced; the
    budget at sample ``k`` is :meth:`~.adversary.AdversarySettings.sims_at`, so the first
    violation of a level counts the budget up to the first window sample above it, and the curve
    has one point per compiled block from the first that reaches the window (``progress``: the
    adversary's, per simulated second)."""
    r = adversary(pb, adv, seed=seed, bound=bound, progress=progress)
    n = len(r.t)
    win = r.t >= float(pb.cell.transient)
    e_win = np.where(win, r.e, -np.inf)
    first = []
    for level in np.atleast_1d(b):
        over = np.flatnonzero(e_win > float(level))
        first.append(float(adv.sims_at(over[0], n)) if over.size else math.nan)
    ends = r.block_end
    keep = np.asarray([bool(win[:m].any()) for m in ends])
    best_so_far = np.asarray([e_win[:m].max() for m in ends[keep]])
    return SearchRun(
        method="rollout",
        seed=seed,
        best=r.worst,
        best_z=np.zeros(0),
        sims=r.sims,
        first_violation=tuple(first),
        curve_sims=np.asarray(adv.sims_at(ends[keep] - 1, n), float),
        curve_best=best_so_far,
        wall_s=r.wall_s,
        curve_wall_s=r.block_wall_s[keep],
        noise_unit=r.noise_unit,
        held=r.held,
    )


def best_at(runs: list[SearchRun], *, sims: float | None = None, wall_s: float | None = None) -> float:
    """The best [m] over ``runs`` of each run's best so far once it had spent ``sims`` simulations
    or ``wall_s`` seconds (NaN: no run had a point by then)."""
    vals = []
    for r in runs:
        x = r.curve_sims if sims is not None else r.curve_wall_s
        if x is None:
            continue
        limit = sims if sims is not None else wall_s
        ok = np.asarray(x, float) <= float(limit) * (1 + 1e-9)
        if ok.any():
            vals.append(float(np.asarray(r.curve_best)[ok].max()))
    return max(vals) if vals else math.nan


@dataclass(frozen=True)
class MethodSummary:
    """One method's runs over the seeds of one cell against one requirement (``b`` [m]):
    ``best`` [m] the best over the seeds, ``median_best`` [m] the median of the runs' bests;
    ``falsified`` of ``runs`` found a violation of ``b``; ``sims_median``: the median over the
    falsified runs of the budget to the first violation with its 95 % percentile-bootstrap CI
    (``sims_ci_low``, ``sims_ci_high``; NaN: none); ``budget`` the largest run's budget
    [simulations] and ``wall_s`` [s] the median run's wall time."""

    method: str
    requirement: str
    b: float
    runs: int
    best: float
    median_best: float
    falsified: int
    sims_median: float
    sims_ci_low: float
    sims_ci_high: float
    budget: int
    wall_s: float = math.nan

    @property
    def rate(self) -> float:
        """Falsification rate (fraction of the runs)."""
        return self.falsified / self.runs if self.runs else math.nan


def summarise(runs: list[SearchRun], *, seed: int, cell: int, k: int = 0, b: float = math.nan) -> MethodSummary:
    """The :class:`MethodSummary` of one method's runs against requirement ``k`` (level ``b``;
    the bootstrap's Generator from ``rng_from_seed(seed, 17, cell, method index, k)``)."""
    method = runs[0].method
    hits = np.asarray([r.first_violation[k] for r in runs if r.falsified(k)], float)
    rng = rng_from_seed(seed, 17, cell, METHODS.index(method), k)
    med, lo, hi = bootstrap_median_ci(hits, rng=rng) if hits.size else (math.nan,) * 3
    bests = np.asarray([r.best for r in runs], float)
    return MethodSummary(
        method=method,
        requirement=REQUIREMENTS[k],
        b=float(b),
        runs=len(runs),
        best=float(bests.max()),
        median_best=float(np.median(bests)),
        falsified=int(hits.size),
        sims_median=float(med),
        sims_ci_low=float(lo),
        sims_ci_high=float(hi),
        budget=int(math.ceil(max(r.sims for r in runs))),
        wall_s=float(np.median([r.wall_s for r in runs])),
    )


def bias_patterns() -> np.ndarray:
    """The constant-bias adversaries' unit biases (96, 6): every sign pattern of the six
    components at full amplitude (64), then every one of x, y, vx, vy, omega with no bias
    on theta (32, the naive test: a constant sensor bias)."""
    six = np.asarray([[1.0 if (j >> c) & 1 else -1.0 for c in range(6)] for j in range(64)])
    five = np.asarray([[1.0 if (j >> c) & 1 else -1.0 for c in range(5)] for j in range(32)])
    return np.concatenate([six, np.insert(five, 2, 0.0, axis=1)])


def bias_baseline(
    pb: Problem, space: JointSpace, own: np.ndarray, *, n_dir: int = 8, batch: int = 96
) -> tuple[float, np.ndarray]:
    """The best constant-bias adversary: every bias of :func:`bias_patterns` with each of the
    constant disturbances ``own`` (the vehicle's own draw, unit (3,)) and ``n_dir`` planar
    directions at the largest admissible magnitude x yaw +-1; returns (its ultimate error [m],
    its search vector); scored in batches of ``batch``."""
    ang = np.arange(n_dir) * 2 * np.pi / n_dir
    dist = [np.asarray(own, float)] + [[np.cos(a), np.sin(a), w] for w in (-1.0, 1.0) for a in ang]
    dist = np.asarray(dist)
    if space.dist.bound == "box":  # the box's largest push in a direction reaches its edge
        dist[1:, :2] = dist[1:, :2] / np.max(np.abs(dist[1:, :2]), axis=1, keepdims=True)
    pats = bias_patterns()
    unit = np.repeat(dist, len(pats), axis=0)
    bias = np.tile(pats, (len(dist), 1))
    z = bias_params(space, unit, bias)
    score = true_objective(pb, space)
    pad = (-len(z)) % batch
    zz = np.concatenate([z, np.repeat(z[-1:], pad, axis=0)])
    s = np.concatenate([score(zz[i : i + batch]) for i in range(0, len(zz), batch)])[: len(z)]
    j = int(np.argmax(s))
    return float(s[j]), z[j]


@dataclass(frozen=True)
class MethodComparison:
    """One cell's method comparison: requirement levels ``b`` (:data:`REQUIREMENTS` order) [m];
    ``bias_best`` [m] the best constant-bias adversary (NaN: the noise is not searched) and
    ``bias_z`` its vector; ``runs`` every method's run for every seed; ``summaries`` per
    requirement and method (:data:`REQUIREMENTS` x :data:`METHODS` order)."""

    b: tuple[float, ...]
    bias_best: float
    bias_z: np.ndarray | None
    runs: tuple[SearchRun, ...]
    summaries: tuple[MethodSummary, ...]

    def best_run(self, method: str | None = None) -> SearchRun:
        """The run with the highest score (of ``method``; ``None``: of all)."""
        pool = [r for r in self.runs if method is None or r.method == method]
        return max(pool, key=lambda r: r.best)

    def methods(self) -> tuple[str, ...]:
        """The methods compared, in :data:`METHODS` order."""
        seen = {r.method for r in self.runs}
        return tuple(m for m in METHODS if m in seen)

    def equal_budgets(self) -> dict[str, Any]:
        """Each method's best over its seeds at equal simulations and at equal wall time: at the
        smallest of the methods' median run budgets ``sims`` and median run wall times ``wall_s``
        [s] (the methods' runs are sequential, each seed a run of its own)."""
        ms = self.methods()
        per = {m: [r for r in self.runs if r.method == m] for m in ms}
        sims = min(float(np.median([r.sims for r in rs])) for rs in per.values())
        wall = min(float(np.median([r.wall_s for r in rs])) for rs in per.values())
        return {
            "sims": sims,
            "wall_s": wall,
            "at_sims": {m: best_at(rs, sims=sims) for m, rs in per.items()},
            "at_wall": {m: best_at(rs, wall_s=wall) for m, rs in per.items()},
        }


def compare_methods(
    pb: Problem,
    space: JointSpace,
    opts: WorstCaseOptions | None = None,
    *,
    b_mc: float,
    cell: int,
    own: np.ndarray,
    progress: Callable[[int, int, float], None] | None = None,
    **old: Any,
) -> MethodComparison:
    """Every method of ``opts.methods`` (:data:`METHODS`; the adversary with ``opts.adversary()``)
    with ``opts.seeds`` seeds (run ``j`` of method ``m`` has the seed
    ``opts.search_seed + 100000 (m + 1) + 1000 cell + j``) at the budget
    ``population x generations`` (:meth:`~.options.WorstCaseOptions.cem`), and first the
    constant-bias baseline (noise searched; ``own``: the vehicle's own disturbance draw, unit
    (3,)), whose error is the level of ``b_bias`` (NaN: never falsified).  ``progress(run, runs,
    best)`` after each run.  The search's options one by one (``seeds=``, ``population=``, ...,
    the call form before ``opts``) raise a one-line ``TypeError`` that gives the call with ``opts``."""
    if opts is None or old:
        given = f" (got {', '.join(sorted(old))})" if old else ""
        raise TypeError(
            "compare_methods: the search's options are one WorstCaseOptions: call "
            f"compare_methods(pb, space, opts, b_mc=..., cell=..., own=...){given}"
        )
    seeds, base_seed, methods = int(opts.seeds), int(opts.search_seed), tuple(opts.methods)
    search, gs, adv = opts.cem(), opts.gradient(), opts.adversary()
    bias_best, bias_z = bias_baseline(pb, space, own) if space.noise is not None else (math.nan, None)
    b = (float(b_mc), float(bias_best))
    runs: list[SearchRun] = []
    n = len(methods) * seeds
    for mi, method in enumerate(METHODS):
        if method not in methods:
            continue
        for j in range(seeds):
            seed = base_seed + 100_000 * (mi + 1) + 1000 * cell + j
            runs.append(run_method(method, pb, space, b=b, seed=seed, gs=gs, search=search, adv=adv))
            if progress is not None:
                progress(len(runs), n, max(x.best for x in runs))
    summaries = tuple(
        summarise([r for r in runs if r.method == m], seed=base_seed, cell=cell, k=k, b=b[k])
        for k in range(len(REQUIREMENTS))
        for m in METHODS
        if m in methods
    )
    return MethodComparison(b=b, bias_best=bias_best, bias_z=bias_z, runs=tuple(runs), summaries=summaries)
