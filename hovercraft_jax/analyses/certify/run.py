"""The ``certify`` command's work: per reduced cell of a study, a candidate set from simulated
states, the invariance check (:mod:`.invariance`), and the gate: the study's noise and disturbance
level first; if that does not close, the same check at each fallback level (both amplitudes scaled
to it), reporting the largest level that closes.  The lower bounds beside ``U``: the largest window
maximum of ``||e||`` over the study's Monte Carlo vehicles (the project's engine) and, at the
study's level, the per-sample adversary's worst (``analyses.worstcase.adversary``).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ...mc import Cell, run_cell
from ...study.build import build_cell
from ...study.parse import Study
from ..worstcase.adversary import AdversarySettings, adversary
from ..worstcase.problem import make_worstcase_problem
from .charts import CHARTS, Chart
from .closed_loop import Adversary, simulate_reduced
from .grid import Grid
from .invariance import CheckSettings, InvarianceResult, candidate_set, check_invariance
from .reduced import ReducedCell, reduced_cell

__all__ = [
    "CertifyOptions",
    "LevelResult",
    "CellCertificate",
    "CertifyPlan",
    "certify_plan",
    "certify_level",
    "certify_cell",
    "scaled",
    "random_found",
    "adversary_found",
    "interval_text",
]


@dataclass(frozen=True)
class CertifyOptions:
    """The check's fixed budget and its candidate set.

    levels: the fallback levels tried (in order) when the study's level does not close (noise and
    disturbance amplitudes scaled so that their largest component is the level); cells: grid cells
    per coordinate; chart: the grid's coordinates (:data:`~.charts.CHARTS`); pad: the grid's margin
    about the simulated states on each side [spans of the states]; dilation: cells added about each
    simulated state; trajectories, steps, keep_from: the candidate's simulations (``trajectories``
    each of the random and the vertex adversary, ``steps`` samples, states kept from ``keep_from``);
    check: the invariance check's settings; bound: the disturbance set (``"box"`` or ``"disk"``);
    adversary: rerun the per-sample adversary for the found worst at the study's level;
    mc_vehicles: Monte Carlo vehicles for the random maximum (None: the study's).
    """

    levels: tuple[float, ...] = (0.025, 0.01)
    cells: tuple[int, ...] = (24, 24, 24, 24)
    chart: str = "state"
    pad: float = 0.5
    dilation: int = 1
    trajectories: int = 1000
    steps: int = 1000
    keep_from: int = 300
    check: CheckSettings = CheckSettings()
    bound: str = "box"
    adversary: bool = True
    mc_vehicles: int | None = None

    def __post_init__(self) -> None:
        if self.chart not in CHARTS:
            raise ValueError(f"certify: chart = {self.chart!r}: allowed is one of {', '.join(CHARTS)}")
        if len(self.cells) != 4 or min(self.cells) < 2:
            raise ValueError(f"certify: cells = {self.cells!r}: allowed is four integers >= 2")


@dataclass(frozen=True)
class LevelResult:
    """The check at one noise and disturbance level [the largest component]: the reduced cell it
    ran on, the invariance result, the largest simulated ``||s|| / lambda`` of the candidate's
    states [m] and the random Monte Carlo maximum of ``||e||`` [m] at that level."""

    level: float
    reduced: ReducedCell
    result: InvarianceResult
    simulated_s_bound: float
    found_random: float

    @property
    def certified(self) -> bool:
        return self.result.certified


@dataclass(frozen=True)
class CellCertificate:
    """One study cell's gate: ``levels`` in the order run (the study's first); ``found_adversary``
    [m]: the per-sample adversary's worst at the study's level (NaN when not run); ``closes``: the
    largest level whose check closed (None: none)."""

    index: int
    label: str
    levels: tuple[LevelResult, ...]
    found_adversary: float
    wall_s: float

    @property
    def closes(self) -> float | None:
        ok = [r.level for r in self.levels if r.certified]
        return max(ok) if ok else None


@dataclass(frozen=True)
class CertifyPlan:
    """What a run would do: per cell its label and reduced cell (or the reason it has none)."""

    cells: tuple[tuple[int, str, ReducedCell | None, str | None], ...]
    options: CertifyOptions


def certify_plan(study: Study, options: CertifyOptions) -> CertifyPlan:
    """The study's cells and whether each is a reduced cell the check supports."""
    rows = []
    for i, cfg in enumerate(study.cells()):
        try:
            rows.append(
                (i, study.cell_label(i), reduced_cell(build_cell(cfg, study.settings), bound=options.bound), None)
            )
        except ValueError as err:
            rows.append((i, study.cell_label(i), None, str(err)))
    return CertifyPlan(cells=tuple(rows), options=options)


def scaled(rc: ReducedCell, level: float) -> ReducedCell:
    """``rc`` with its noise and disturbance amplitudes scaled so that their largest is ``level``."""
    top = max(max(rc.noise), max(rc.disturbance))
    f = level / top if top > 0 else 0.0
    return dataclasses.replace(
        rc, noise=tuple(x * f for x in rc.noise), disturbance=tuple(x * f for x in rc.disturbance)
    )


def _visited(rc: ReducedCell, options: CertifyOptions, rng: np.random.Generator) -> np.ndarray:
    """States of the candidate's simulations: random and vertex adversaries from small errors."""
    n = options.trajectories
    z0 = np.stack(
        [
            rng.uniform(-0.1, 0.1, n),
            rng.uniform(-0.1, 0.1, n),
            rng.uniform(-0.1, 0.1, n),
            rc.w + rng.uniform(-0.1, 0.1, n),
        ],
        1,
    )
    runs = [
        simulate_reduced(rc, z0, options.steps, rng=rng, adversary=Adversary(kind), keep_from=options.keep_from)
        for kind in ("random", "vertex")
    ]
    return np.concatenate([r.reshape(-1, 4) for r in runs])


def _grid(chart: Chart, visited: np.ndarray, options: CertifyOptions) -> Grid:
    y = np.stack(chart.to_chart(tuple(visited.T)), 1)
    lo, hi = y.min(0), y.max(0)
    span = np.maximum(hi - lo, 1e-6)
    lo, hi = lo - options.pad * span, hi + options.pad * span
    n = np.asarray(options.cells)
    return Grid(tuple(float(x) for x in lo), tuple(float(x) for x in (hi - lo) / n), tuple(int(x) for x in n))


def random_found(cell: Cell, *, seed: int, cell_index: int, vehicles: int, chunk: int) -> float:
    """The largest window maximum of ``||e||`` [m] over ``vehicles`` Monte Carlo vehicles of ``cell``."""
    out = run_cell(cell, seed=seed, cell_index=cell_index, vehicles=vehicles, chunk=chunk)
    return float(np.max(out["ult"])) if out is not None else float("nan")


def adversary_found(cell: Cell, *, seed: int, cell_index: int, bound: str) -> float:
    """The per-sample adversary's window maximum of ``||e||`` [m] on vehicle 0 of ``cell``."""
    pb = make_worstcase_problem(cell, seed=seed, cell_index=cell_index, vehicle=0)
    return float(adversary(pb, AdversarySettings(), seed=seed, bound=bound).worst)


def _level_cell(cell: Cell, rc: ReducedCell, level: float) -> Cell:
    """The Monte Carlo cell with its noise and disturbance amplitudes scaled as :func:`scaled`."""
    top = max(max(rc.noise), max(rc.disturbance))
    f = level / top if top > 0 else 0.0
    draws = dataclasses.replace(
        cell.draws, noise=np.asarray(cell.draws.noise) * f, dist_level=np.asarray(cell.draws.dist_level) * f
    )
    return dataclasses.replace(cell, draws=draws)


def certify_level(
    rc: ReducedCell, options: CertifyOptions, *, seed: int, progress: Callable[[str], None] | None = None
) -> tuple[InvarianceResult, float]:
    """The candidate set of ``rc`` and its invariance check; also the simulated ``max ||s|| / beta``."""
    rng = np.random.default_rng(seed)
    visited = _visited(rc, options, rng)
    chart = Chart(options.chart, k=rc.k, theta_max=rc.theta_max)
    grid = _grid(chart, visited, options)
    start = candidate_set(grid, chart, visited, options.dilation)
    result = check_invariance(rc, chart, start, options.check, seed=seed + 1, progress=progress)
    return result, float(np.max(np.hypot(visited[:, 0], visited[:, 1])) / rc.beta)


def certify_cell(
    study: Study,
    index: int,
    options: CertifyOptions,
    *,
    progress: Callable[[str], None] | None = None,
) -> CellCertificate:
    """The gate on cell ``index`` of ``study`` (module docstring)."""
    t0 = time.perf_counter()
    say = progress or (lambda s: None)
    cell = build_cell(study.cells()[index], study.settings)
    base = reduced_cell(cell, bound=options.bound)
    own = max(max(base.noise), max(base.disturbance))
    seed = int(study.settings.seed)
    vehicles = int(options.mc_vehicles or study.settings.vehicles)
    results = []
    for level in (own, *[x for x in options.levels if x < own]):
        rc = scaled(base, level)
        say(f"level {level:g}: the candidate set and its check")
        inv, s_bound = certify_level(rc, options, seed=seed, progress=say)
        say(f"level {level:g}: {vehicles} Monte Carlo vehicles for the random maximum")
        chunk = min(vehicles, int(study.settings.chunk))
        found = random_found(
            _level_cell(cell, base, level), seed=seed, cell_index=index, vehicles=vehicles, chunk=chunk
        )
        results.append(LevelResult(level=level, reduced=rc, result=inv, simulated_s_bound=s_bound, found_random=found))
        verdict = f"certified, U = {inv.U:.4g} m" if inv.certified else f"not certified ({inv.reason})"
        say(f"level {level:g}: {verdict}")
        if inv.certified:
            break
    adv = float("nan")
    if options.adversary:
        say("the per-sample adversary at the study's level")
        adv = adversary_found(cell, seed=seed, cell_index=index, bound=options.bound)
    return CellCertificate(
        index=index,
        label=study.cell_label(index),
        levels=tuple(results),
        found_adversary=adv,
        wall_s=time.perf_counter() - t0,
    )


def interval_text(found: float, U: float) -> str:
    """``sup in [found, U]`` as the report quotes it, marked loose where ``U > 2 found``."""
    loose = " (loose: U > 2 found)" if math.isfinite(found) and U > 2 * found else ""
    return f"sup ||e|| in [{found:.4g}, {U:.4g}] m{loose}"
