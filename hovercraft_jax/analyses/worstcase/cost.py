"""What a ``worst-case`` run costs, each kind of work priced by a probe of its own.

The kinds: the cell's random Monte Carlo (sweep chunks: :func:`~hovercraft_jax.study.run_cost.probe`
at the study's whole horizon and chunk, so a run in the same process reuses its compilation);
the *search samples* (a batch of true-loop closed loops, :func:`~.problem.evaluate` through
:func:`~.compare.true_objective`: timed at the population's batch size and, where there are
random constant draws, at theirs, both at the cell's whole horizon; the first call compiles,
the next ones are the steady state); the random constant draws themselves
(:func:`~hovercraft_jax.mc.draw_vehicles` of that many vehicles); the *gradients* of the method
comparison (:func:`~.compare.surrogate_gradient` at the gradient starts' batch size); the
*traces* (the full run of one realisation, :func:`~.problem.worst_trace`); the receding-horizon
adversary's *blocks* (one compiled call of :mod:`.adversary` per simulated second: timed on
the cell, its first call compiling).  A batch of another
size ``P`` costs ``a + b P``, the line through the two measured batch sizes (one measured:
proportional to ``P`` above it, the measured time below it, since a batch costs at least its
loop's overhead); every distinct batch size compiles once per distinct cell structure, at the
measured compile time, and so does the trace of the searched noise.  The search's generations
are sequential, so every generation is one call: the count of calls, not of simulations, is the
work.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import partial
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from ...core.keys import vehicle_key
from ...core.simulate import initial_state
from ...mc import draw_vehicles
from ...study.build import build_cell
from ...study.parse import Study
from ...study.run_cost import WorkCost, compile_key, time_calls
from .adversary import adversary_block
from .compare import GRAD_COST, surrogate_gradient, true_objective
from .options import WorstCaseOptions, resolve_search
from .problem import evaluate_candidates, make_worstcase_problem, worst_trace
from .space import constant_params

__all__ = ["SearchProbe", "probe_search", "search_costs", "BIAS_BATCH", "BIAS_BATCHES"]

#: the constant-bias baseline's batch size and batches (17 disturbances x 96 bias patterns)
BIAS_BATCH, BIAS_BATCHES = 96, 17


@dataclass(frozen=True)
class SearchProbe:
    """The measured costs of one cell's search: ``pop_s`` [s] a population batch (``population``
    members, the searched space), ``fixed_s`` [s] the random constant draws' batch (``fixed``
    members, the vehicle's key noise; NaN: none), ``grad_s`` [s] one batch of gradients
    (``starts`` members; NaN: none), the compile times [s] of a search batch and of a
    gradient (each the first call's time less the steady call's), ``draws_s`` [s] drawing the
    random constant draws (steady), ``trace_s`` [s] one trace and ``trace_compile_s`` [s] its
    compilation; ``block_s`` [s] one block of the adversary and ``block_compile_s`` [s] its
    compilation (NaN: the run has no adversary)."""

    population: int
    pop_s: float
    fixed: int
    fixed_s: float
    starts: int
    grad_s: float
    eval_compile_s: float
    grad_compile_s: float
    draws_s: float = 0.0
    trace_s: float = 0.0
    trace_compile_s: float = 0.0
    block_s: float = math.nan
    block_compile_s: float = 0.0

    def batch_s(self, members: int) -> float:
        """Seconds [s] of a search batch of ``members`` (module docstring)."""
        p0, t0 = self.population, self.pop_s
        if self.fixed and math.isfinite(self.fixed_s) and self.fixed != p0:
            b = max((self.fixed_s - t0) / (self.fixed - p0), 0.0)
            if b > 0:  # the line's shape from both sizes, its level from the population's batch
                a = max(t0 - b * p0, 0.0)
                return t0 * (a + b * members) / (a + b * p0) if a + b * p0 > 0 else t0
        return t0 * max(members, p0) / p0


def probe_search(study: Study, opts: WorstCaseOptions, i: int) -> SearchProbe:
    """Time cell ``i``'s search batches and gradients (module docstring) at the study's horizon."""
    s = study.settings
    cell = build_cell(study.cells()[i], s)
    pb = make_worstcase_problem(cell, seed=s.seed, cell_index=i, vehicle=int(opts.vehicle))
    joint = opts.joint(s.duration, np.asarray(cell.draws.noise, float))
    rng = np.random.default_rng(0)
    dtype = jnp.result_type(float)
    pop = int(opts.population)
    score = true_objective(pb, joint)
    z = float(opts.sigma0) * rng.standard_normal((pop, joint.dim))
    first, pop_s = time_calls(lambda: score(z))
    compile_s = max(first - pop_s, 0.0)
    n_fixed = int(opts.random_fixed)
    fixed_s = draws_s = math.nan
    if n_fixed:
        space = joint.dist
        keys = jax.vmap(partial(vehicle_key, s.seed, i))(jnp.arange(n_fixed))
        _, draws_s = time_calls(lambda: draw_vehicles(keys, cell)[2].value, repeat_s=0.0)
        zf = jnp.asarray(constant_params(space, rng.uniform(-1, 1, (n_fixed, 3))), dtype)
        _, fixed_s = time_calls(lambda: evaluate_candidates(pb, space.decode(zf, pb.level))[0])
    first, trace_s = time_calls(lambda: worst_trace(pb, joint.dist, np.zeros(joint.dist.dim)).e, repeat_s=0.0)
    trace_compile = max(first - trace_s, 0.0)
    grad_s = grad_compile = math.nan
    starts = int(opts.grad_starts)
    if int(opts.seeds) and joint.noise is not None:
        zg = float(opts.sigma0) * rng.standard_normal((starts, joint.dim))
        g = opts.gradient()
        first, grad_s = time_calls(
            lambda: surrogate_gradient(pb, joint, zg, width=g.width0, temperature=g.temperature)[1]
        )
        grad_compile = max(first - grad_s, 0.0)
    block_s, block_compile = _probe_adversary(pb, opts, joint.dist.bound) if _adversary_runs(opts) else (math.nan, 0.0)
    return SearchProbe(
        pop,
        pop_s,
        n_fixed,
        fixed_s,
        starts,
        grad_s,
        compile_s,
        grad_compile,
        draws_s,
        trace_s,
        trace_compile,
        block_s,
        block_compile,
    )


def _adversary_runs(opts: WorstCaseOptions) -> int:
    """How many adversary runs one cell makes: the comparison's seeds where it compares the
    rollout method, one where the single search is the adversary's."""
    if int(opts.seeds):
        return int(opts.seeds) if "rollout" in tuple(opts.methods) else 0
    return 1 if opts.method == "rollout" else 0


def _blocks(pb: Any, opts: WorstCaseOptions) -> tuple[int, int]:
    """The adversary's block length [samples] and blocks per run of the problem ``pb``."""
    n = pb.cell.run.n_samples()
    block = int(opts.adversary().block) or max(int(round(1.0 / float(pb.cell.run.Ts))), 1)
    return block, -(-n // block)


def _probe_adversary(pb: Any, opts: WorstCaseOptions, bound: str) -> tuple[float, float]:
    """(steady seconds, compile seconds) of one adversary block of ``pb``."""
    dtype = jnp.result_type(float)
    st = opts.adversary()
    block, _ = _blocks(pb, opts)
    n = pb.cell.run.n_samples()
    state = initial_state(pb.X0, dtype, pb.cell.run.controller)
    key = jax.random.key(0)
    ks = jnp.arange(block)
    first, steady = time_calls(lambda: adversary_block(pb, state, ks, key, st, bound, n)[1][0], repeat_s=0.0)
    return steady, max(first - steady, 0.0)


def _cell_work(opts: WorstCaseOptions, noise: bool) -> tuple[dict[int, int], int, set[tuple[object, ...]]]:
    """One cell's search batches (batch size -> calls), its gradient batches and the functions it
    compiles (``("eval", variant, batch size)``,
    ``("trace", variant)``, ``("grad",)``; variant ``"noise"``: the noise searched, ``"key"``: the
    vehicle's key noise)."""
    pop, gens, seeds = int(opts.population), int(opts.generations), int(opts.seeds)
    variant = "noise" if noise else "key"
    calls: dict[int, int] = {}
    shapes: set[tuple[object, ...]] = {("trace", "key")} | ({("trace", "noise")} if noise else set())

    def add(size: int, k: int) -> None:
        calls[size] = calls.get(size, 0) + k
        shapes.add(("eval", variant, size))

    if int(opts.random_fixed):
        shapes.add(("eval", "key", int(opts.random_fixed)))
    grads = 0
    if seeds == 0:
        if opts.seeded and int(opts.random_fixed):  # the seeding draws (without noise: the draws' own batch)
            add(int(opts.random_fixed), 1)
        add(pop, gens)
    else:
        methods = tuple(opts.methods)
        if noise:
            add(BIAS_BATCH, BIAS_BATCHES)
        add(pop, sum(m in methods for m in ("random", "cem")) * seeds * gens)
        if "grad_cem" in methods:
            starts, steps = int(opts.grad_starts), int(opts.grad_steps)
            grads = seeds * steps
            shapes.add(("grad",))
            add(starts, seeds * steps)  # each gradient iterate scored on the true loop
            left = (pop * gens - steps * starts * (GRAD_COST + 1) - 1) // pop
            if left >= 1:
                add(1, seeds)
                add(pop, seeds * left)
    if _adversary_runs(opts):
        shapes |= {("block",), ("trace", "held")}
    return calls, grads, shapes


def search_costs(study: Study, opts: WorstCaseOptions, chosen: Sequence[int], sp: SearchProbe) -> tuple[WorkCost, ...]:
    """The search work of cells ``chosen`` at the probe ``sp``'s costs (module docstring), less
    the compilations of the probe (made on the first cell; a run in the same process reuses them)."""
    s = study.settings
    batches: dict[int, int] = {}
    grads = fixed = traces = blocks = 0
    shapes: set[tuple[object, ...]] = set()
    probed: set[tuple[object, ...]] = set()
    for i in chosen:
        cell = build_cell(study.cells()[i], s)
        noise = "noise" in resolve_search(opts.search, np.asarray(cell.draws.noise, float))
        structure = compile_key(cell, cell.run.n_samples(), 0, 0)
        calls, g, sh = _cell_work(opts, noise)
        for size, k in calls.items():
            batches[size] = batches.get(size, 0) + k
        grads += g
        fixed += 1 if int(opts.random_fixed) else 0
        traces += 2 + (len(tuple(opts.methods)) if int(opts.seeds) else 0)
        if _adversary_runs(opts):
            pb = make_worstcase_problem(cell, seed=s.seed, cell_index=i, vehicle=int(opts.vehicle))
            blocks += _adversary_runs(opts) * _blocks(pb, opts)[1]
        shapes |= {(structure, *x) for x in sh}
        if not probed:
            v = "noise" if noise else "key"
            probed = {(structure, "eval", v, int(opts.population)), (structure, "eval", "key", int(opts.random_fixed))}
            probed |= {(structure, "trace", "key")} | ({(structure, "grad")} if math.isfinite(sp.grad_s) else set())
            probed |= {(structure, "block")} if math.isfinite(sp.block_s) else set()
    fresh = shapes - probed
    n_grad = sum(1 for x in fresh if x[1] == "grad")
    n_trace = sum(1 for x in fresh if x[1] == "trace")
    n_block = sum(1 for x in fresh if x[1] == "block")
    calls = sum(batches.values())
    costs = [
        WorkCost(
            "search batches",
            calls,
            sum(k * sp.batch_s(size) for size, k in batches.items()) / max(calls, 1),
            len(fresh) - n_grad - n_trace - n_block,
            sp.eval_compile_s,
        ),
        WorkCost("traces", traces, sp.trace_s, n_trace, sp.trace_compile_s),
    ]
    if fixed:
        costs.append(WorkCost("random constant draws", fixed, sp.fixed_s + sp.draws_s))
    if grads:
        costs.append(WorkCost("gradients", grads, sp.grad_s, n_grad, sp.grad_compile_s))
    if blocks:
        costs.append(WorkCost("rollout blocks", blocks, sp.block_s, n_block, sp.block_compile_s))
    return tuple(costs)
