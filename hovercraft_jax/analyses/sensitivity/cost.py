"""What a ``sensitivity`` run costs: its design chunks priced by the study's Monte Carlo probe
(:func:`~hovercraft_jax.study.run_cost.probe`: a design row is one closed loop of the cell, the
same work as a sweep's vehicle; the mixed rows only derive two keys' uniforms instead of one),
one compilation of the design's chunk function per distinct cell structure, and each cell's
bootstrap, timed on random outputs of the design's shape."""

from __future__ import annotations

import math
import time

import jax
import numpy as np

from ...study.build import build_cell
from ...study.parse import Study
from ...study.run_cost import Estimate, Rates, WorkCost, compile_key, probe, with_costs, work_estimate
from .estimator import bootstrap_rng, sobol_groups
from .options import SensitivityOptions

__all__ = ["design_runs", "bootstrap_seconds", "sensitivity_estimate"]

#: resamples the bootstrap's probe runs (its time scales linearly in resamples)
_PROBE_RESAMPLES = 20


def design_runs(samples: int, groups: int) -> int:
    """Closed loops of one cell's design: N (D + 2)."""
    return int(samples) * (int(groups) + 2)


def bootstrap_seconds(samples: int, groups: int, outputs: int, resamples: int) -> float:
    """Seconds [s] of one cell's estimate with ``resamples`` resamples, timed on random outputs."""
    rng = np.random.default_rng(0)
    f_a, f_b = rng.random((2, outputs, samples))
    f_ab = rng.random((groups, outputs, samples))
    t0 = time.perf_counter()
    sobol_groups(f_a, f_b, f_ab, confidence=0.95, resamples=_PROBE_RESAMPLES, rng=bootstrap_rng(0))
    return (time.perf_counter() - t0) * max(int(resamples), 1) / _PROBE_RESAMPLES


def sensitivity_estimate(
    study: Study, opts: SensitivityOptions, groups: int, *, samples: int, setup_s: float = 0.0
) -> tuple[Estimate, Rates]:
    """The estimate of a run over every cell of ``study`` with ``groups`` groups and N =
    ``samples`` (module docstring), and the probe's rates."""
    s = study.settings
    rates = probe(study, traces=False)
    cells = study.cells()
    built = [build_cell(c, s) for c in cells]
    runs = design_runs(samples, groups)
    nd = jax.device_count()
    chunk = -(-max(2 * nd, min(int(s.chunk), runs)) // nd) * nd  # the engine's rounding
    n_samples = [c.run.n_samples() for c in built]
    chunks = [math.ceil(runs / chunk) for _ in built]
    structures = len({compile_key(c, n, 0, chunk) for c, n in zip(built, n_samples, strict=True)})
    work = sum(k * chunk * n for k, n in zip(chunks, n_samples, strict=True))
    base = work_estimate(
        rates.basis,
        cells=len(cells),
        vehicles=runs,
        vehicle_seconds=sum(runs * n * float(c.run.Ts) for c, n in zip(built, n_samples, strict=True)),
        vehicle_samples=runs * sum(n_samples),
    )
    boot = bootstrap_seconds(samples, groups, len(opts.outputs), opts.resamples)
    costs = (
        WorkCost(
            "design chunks",
            float(sum(chunks)),
            work / max(sum(chunks), 1) * rates.s_per_vehicle_sample,
            structures,
            rates.compile_s,
        ),
        WorkCost("bootstraps", float(len(cells)), boot),
    )
    rows = len(cells) * len(opts.outputs) * groups
    disk = 130.0 * rows + 400.0 * rows  # a csv row, and its entry in sensitivity.json
    return with_costs(base, costs, setup_s=setup_s, disk_bytes=disk), rates
