"""What a ``tune`` run costs, priced by a probe of its own work: a *candidate batch* (every
candidate of a generation on one cell's vehicles, one vmapped batch, and the summary rows it is
scored by: :func:`~.problem.evaluate` on the first cell alone, at the search's population and
vehicles and the study's horizon; twice: the first call compiles).

A generation is one such batch per cell; the search runs ``ceil(budget / population)``
generations (the last one padded to the population), then the validation one batch per cell on
``validation_vehicles`` vehicles, priced as a candidate batch scaled by the vehicles (the same
kind of work, a larger batch); ``--pareto`` does all of it once per start radius.  A batch shape
compiles once per distinct cell structure (the search's and the validation's shape: two).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ...study.parse import Study
from ...study.run_cost import WorkCost, compile_key, time_calls
from .options import TuneOptions
from .problem import evaluate_gains, make_tune_problem

__all__ = ["TuneProbe", "probe_tune", "tune_costs"]


@dataclass(frozen=True)
class TuneProbe:
    """The measured costs of a tuning: ``batch_s`` [s] one cell's candidate batch (``population``
    candidates x ``vehicles`` vehicles, steady) and ``compile_s`` [s] its compilation;
    ``cells`` of the study, of ``structures`` distinct cell structures (each compiles its own)."""

    population: int
    vehicles: int
    batch_s: float
    compile_s: float
    cells: int
    structures: int


def _population(opts: TuneOptions, dim: int) -> int:
    """The candidates per generation (pycma's default for the ``dim`` tuned gains, as :func:`~.run.tune`)."""
    return int(opts.population or 4 + int(3 * np.log(dim)))


def probe_tune(study: Study, opts: TuneOptions) -> TuneProbe:
    """Time a candidate batch on the first cell (module docstring)."""
    pb = make_tune_problem(study, opts)
    one = dataclasses.replace(
        pb,
        cells=pb.cells[:1],
        labels=pb.labels[:1],
        values=pb.values[:1],
        nominal=pb.nominal[:1],
        margins=pb.margins[:1],
    )
    pop = _population(opts, pb.space.dim)
    gains = np.repeat(np.asarray(pb.space.nominal, float)[None], pop, axis=0)
    first, steady = time_calls(lambda: evaluate_gains(one, gains, pad_to=pop).objective)
    structures = len({compile_key(c, c.run.n_samples(), 0, 0) for c in pb.cells})
    return TuneProbe(pop, pb.vehicles, steady, max(first - steady, 0.0), len(pb.cells), structures)


def tune_costs(opts: TuneOptions, tp: TuneProbe, *, pareto: bool = False) -> tuple[WorkCost, ...]:
    """The candidate batches and the validation of a tuning run (of the whole front with
    ``pareto``) at the probe ``tp``'s costs, less the probe's compilation (made on the first cell;
    the run repeats the probe, so it reuses it)."""
    runs = len(opts.pareto_r0) if pareto else 1
    generations = math.ceil(int(opts.budget) / tp.population)
    val_s = tp.batch_s * int(opts.validation_vehicles) / max(tp.vehicles, 1)
    return (
        WorkCost("candidate batches", runs * generations * tp.cells, tp.batch_s, tp.structures - 1, tp.compile_s),
        WorkCost("validation batches", runs * tp.cells, val_s, tp.structures, tp.compile_s),
    )
