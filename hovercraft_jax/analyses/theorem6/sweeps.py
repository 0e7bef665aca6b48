"""Theorem 6 checker: run the sub-studies of ``studies/theorem6/`` and hold their
per-vehicle results (:class:`SweepData`); ``--seed`` reseeding (:func:`derive_seed`)."""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ...mc import DEFAULT_ANGLE_THRESHOLDS, DEFAULT_THRESHOLDS, converged_mask, settling_times
from ...study import store
from ...study.build import cell_feasibility_margin, cell_margin
from ...study.laws import require_paper_law
from ...study.parse import Study
from ...study.schema import CellConfig
from ...study.sweep import CellExecutor, run_study
from ..study_file import load_study_file
from .definitions import DEFAULT, STUDY_NAMES, Thresholds, escape_level, grid_ratio, lost_mask

__all__ = [
    "SweepData",
    "run_sweeps",
    "load_sub_studies",
    "default_studies_dir",
    "derive_seed",
    "split_cells",
    "sweep_data",
    "FIXED_KEYS",
]

#: parameters reported under a claim's conditions when the sub-study does not sweep them
FIXED_KEYS = (
    "reference.kind",
    "reference.radius",
    "reference.speed",
    "noise.level",
    "disturbance.level",
    "disturbance.model",
    "init.offset",
    "init.heading",
    "gains.k",
    "gains.lam",
    "gains.lam_theta",
    "gains.eps",
    "gains.eps_theta",
    "run.Ts",
)


def derive_seed(seed: int, own: int) -> int:
    """The seed of a sub-study under ``check-theorem6 --seed seed``: derived from ``seed`` and the
    sub-study's ``own`` seed (NumPy ``SeedSequence([seed, own])``; in [0, 2³¹))."""
    return int(np.random.SeedSequence([int(seed) & 0xFFFFFFFF, int(own) & 0xFFFFFFFF]).generate_state(1)[0] >> 1)


def split_cells(arrays: Mapping[str, np.ndarray], n_cells: int) -> list[dict[str, np.ndarray]]:
    """The per-vehicle arrays of each cell of a ``samples.npz`` (stacked (cells, vehicles, ...)): its
    first ``cell_vehicles[i]`` vehicles (all of them when the file has no ``cell_vehicles``)."""
    per = [k for k, v in arrays.items() if np.ndim(v) >= 2 and np.shape(v)[0] == n_cells and k != "trace"]
    used = np.asarray(arrays["cell_vehicles"]) if "cell_vehicles" in arrays else None
    out = []
    for i in range(n_cells):
        n = int(used[i]) if used is not None else None
        out.append({k: np.asarray(arrays[k][i][:n]) for k in per})
    return out


@dataclass(frozen=True)
class SweepData:
    """One sub-sweep's results: its study, resolved cell configs, each cell's per-vehicle arrays
    (``cells[i][name]``, vehicles first; cells may hold different numbers of vehicles) and
    per-cell margins (D-feasibility, feasibility; dimensionless), the wall time [s],
    compilations and whether it was reused."""

    name: str
    study: Study
    cfgs: list[CellConfig]
    cells: list[dict[str, np.ndarray]]
    d_margin: np.ndarray
    f_margin: np.ndarray
    wall_s: float = 0.0
    compilations: int = 0
    reused: bool = False
    thresholds: np.ndarray = field(default_factory=lambda: np.asarray(DEFAULT_THRESHOLDS))
    angle_thresholds: np.ndarray = field(default_factory=lambda: np.asarray(DEFAULT_ANGLE_THRESHOLDS))

    @property
    def seed(self) -> int:
        """The study's seed."""
        return int(self.study.settings.seed)

    @property
    def vehicles(self) -> list[int]:
        """Vehicles per cell."""
        return [int(np.size(c["diverged"])) for c in self.cells]

    @property
    def runs(self) -> int:
        """Vehicle-runs in all cells."""
        return int(sum(self.vehicles))

    def ult(self, i: int) -> np.ndarray:
        """Window-max ‖e‖ [m] per vehicle of cell ``i``."""
        return np.asarray(self.cells[i]["ult"], float)

    def diverged(self, i: int) -> np.ndarray:
        """Diverged flag per vehicle of cell ``i``."""
        return np.asarray(self.cells[i]["diverged"], bool)

    def escape_level(self, i: int, th: Thresholds = DEFAULT) -> float:
        """:func:`~.definitions.escape_level` [m] of cell ``i``."""
        return escape_level(self.cfgs[i], th)

    def lost(self, i: int, th: Thresholds = DEFAULT) -> np.ndarray:
        """Lost flag per vehicle of cell ``i`` (:func:`~.definitions.lost_mask`)."""
        return lost_mask(self.diverged(i), self.ult(i), self.escape_level(i, th))

    @property
    def converge_bound(self) -> float:
        """``study.converge_bound`` [m] of the sub-study."""
        return float(self.study.settings.converge_bound)

    def converged(self, i: int) -> np.ndarray:
        """Converged flag per vehicle of cell ``i`` (:func:`hovercraft_jax.mc.converged_mask`)."""
        return converged_mask(self.diverged(i), self.ult(i), self.converge_bound)

    def kept_ult(self, i: int, th: Thresholds = DEFAULT) -> np.ndarray:
        """Window-max ‖e‖ [m] of the non-lost vehicles of cell ``i``."""
        return self.ult(i)[~self.lost(i, th)]

    def all_ult(self, i: int, th: Thresholds = DEFAULT) -> np.ndarray:
        """Window-max ‖e‖ [m] of every vehicle of cell ``i``, lost ones as +inf (all vehicles counted)."""
        return np.where(self.lost(i, th), np.inf, self.ult(i))

    def settling(self, i: int, *, engine: bool = False, th: Thresholds = DEFAULT) -> tuple[np.ndarray, np.ndarray]:
        """Per-vehicle settling times [s] of ‖e‖ and of the orientation error (non-diverged).

        The last-exceedance grids are geometric (ratio r ≈ 1.12 for ‖e‖, ≈ 1.26 for θ̃) and
        ``settling_times`` reads the largest grid level ≤ factor × bound; with a factor below r
        that level can fall *below* the vehicle's own bound, which it then exceeds inside the
        window, giving a spurious late settling time (``engine=True`` reproduces that).  By
        default the factor is ``settle_factor`` × r, i.e. the smallest grid level ≥
        ``settle_factor`` × the bound."""
        ok = ~self.diverged(i)
        c = self.cells[i]
        f = th.settle_factor
        fp, fa = (f, f) if engine else (f * grid_ratio(self.thresholds), f * grid_ratio(self.angle_thresholds))
        tp = settling_times({"ult": c["ult"][ok], "last_exceed": c["last_exceed"][ok]}, self.thresholds, factor=fp)
        tt = settling_times(
            {"ult": c["theta_max"][ok], "last_exceed": c["last_exceed_theta"][ok]}, self.angle_thresholds, factor=fa
        )
        return tp, tt

    def cells_where(self, match: Mapping[str, float]) -> list[int]:
        """Indices of the cells whose parameters (dotted keys) equal ``match`` (to 1e-12)."""
        return [
            i
            for i, cfg in enumerate(self.cfgs)
            if all(abs(float(cfg.get(k)) - float(x)) < 1e-12 for k, x in match.items())
        ]

    def fixed_keys(self) -> list[str]:
        """The :data:`FIXED_KEYS` this sub-study does not sweep (``level`` sweeps both levels)."""
        swept = set(self.study.axes) | ({"noise.level", "disturbance.level"} if "level" in self.study.axes else set())
        return [k for k in FIXED_KEYS if k not in swept]

    def conditions(self) -> dict[str, Any]:
        """The sub-study's conditions for the report: study file, sizes, window [s], seed, swept
        axes and the value of every :meth:`fixed_keys` parameter."""
        s = self.study.settings
        cond = {
            "study": f"studies/theorem6/{self.name}.toml",
            "vehicles_per_cell": s.vehicles
            if len(set(self.vehicles)) <= 1 and self.vehicles[:1] == [s.vehicles]
            else f"{min(self.vehicles)}–{max(self.vehicles)} (of {s.vehicles})",
            "cells": len(self.cfgs),
            "duration_s": s.duration,
            "window_s": [s.transient, s.duration],
            "seed": s.seed,
            "swept": {k: list(v) for k, v in self.study.axes.items()},
        }
        base = self.cfgs[0]
        for k in self.fixed_keys():
            if base.get(k) is not None:  # unset: e.g. the speed of a Lissajous that sets its rates
                cond[k] = base.get(k)
        return cond


def default_studies_dir() -> Path:
    """``studies/theorem6`` of the source tree."""
    return Path(__file__).resolve().parents[3] / "studies" / "theorem6"


def load_sub_studies(
    *,
    small: bool = False,
    vehicles: int | None = None,
    seed: int | None = None,
    studies_dir: str | Path | None = None,
    names: Sequence[str] = STUDY_NAMES,
) -> dict[str, Study]:
    """The sub-studies by name (parsed and validated, nothing run): the full studies, or with
    ``small`` their ``[quick]`` tables (smaller grids and runs, for smoke tests; not what
    ``check-theorem6 --quick`` runs).  ``vehicles`` overrides every study's; ``seed`` reseeds each
    study with :func:`derive_seed` of it and the study's own seed."""
    sdir = Path(studies_dir) if studies_dir is not None else default_studies_dir()
    out = {}
    for name in names:
        path = sdir / f"{name}.toml"
        st = load_study_file(path, quick=small, overrides={"vehicles": vehicles})
        if seed is not None:
            own = int(st.settings.seed)
            st = load_study_file(path, quick=small, overrides={"vehicles": vehicles, "seed": derive_seed(seed, own)})
        require_paper_law(st, "check-theorem6")
        out[name] = st
    return out


def sweep_data(
    name: str, study: Study, cells: list[dict[str, np.ndarray]], d_margin: np.ndarray | None = None, **info: Any
) -> SweepData:
    """A :class:`SweepData` of ``study``'s per-cell results (margins computed when not given)."""
    cfgs = study.cells()
    if d_margin is None:
        d_margin = np.array([cell_margin(c, study.settings) for c in cfgs])
    f_margin = np.array([cell_feasibility_margin(c, study.settings) for c in cfgs])
    return SweepData(name=name, study=study, cfgs=cfgs, cells=cells, d_margin=d_margin, f_margin=f_margin, **info)


def run_sweeps(
    out: str | Path,
    studies: Mapping[str, Study],
    *,
    log: Callable[[str], None] | None = None,
    keep_cells: bool = False,
    reuse: bool = False,
    command: Sequence[str] = (),
    executor: CellExecutor | None = None,
) -> dict[str, SweepData]:
    """Run every sub-study into ``out/sweeps/NAME`` with :func:`hovercraft_jax.study.sweep.run_study`
    (each a sweep run folder whose ``meta.json`` records ``command``, the argv of the check) and
    load its per-vehicle results; the ``cells/`` folders are deleted afterwards (``samples.npz``
    holds the same data) unless ``keep_cells``.  ``reuse``: keep a finished sub-sweep whose
    ``study.toml`` matches the study exactly (:func:`~hovercraft_jax.study.store.holds_finished`);
    ``executor``: every sub-sweep's cells run as its tasks (:func:`~hovercraft_jax.study.sweep.run_study`)."""
    out = Path(out)
    data: dict[str, SweepData] = {}
    for name, study in studies.items():
        folder = out / "sweeps" / name
        cfgs = study.cells()
        t0 = time.perf_counter()
        compilations = 0
        d_margin = None
        reused = reuse and store.holds_finished(folder, study)
        if not reused:  # a fresh sweep removes an earlier run's results from the folder
            res = run_study(study, folder, command=command, executor=executor)
            if not res.complete:
                raise RuntimeError(f"sweep {name} did not complete")
            d_margin = np.array([res.rows[i].d_margin for i in range(len(cfgs))])
            compilations = res.compilations
        wall = time.perf_counter() - t0
        arrays = store.read_samples(folder)
        if not keep_cells:
            store.remove_cells(folder)
        data[name] = sweep_data(
            name, study, split_cells(arrays, len(cfgs)), d_margin, wall_s=wall, compilations=compilations, reused=reused
        )
        if log:
            log(
                f"sweep {name}: {len(cfgs)} cells x {study.settings.vehicles} vehicles in {wall:.1f} s"
                + (" (reused)" if reused else "")
            )
    return data
