"""Theorem 6 checker: run the sub-studies of ``studies/theorem6/`` and hold their
per-vehicle results (:class:`SweepData`)."""

from __future__ import annotations

import shutil
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ...mc import settling_times
from ...study.build import cell_feasibility_margin, cell_margin
from ...study.parse import Study, load_study
from ...study.schema import CellConfig
from ...study.store import same_study
from ...study.sweep import run_study
from .definitions import (
    SETTLE_FACTOR,
    STUDY_NAMES,
    converge_level,
    converged_mask,
    escape_level,
    grid_ratio,
    lost_mask,
)

__all__ = ["SweepData", "run_sweeps", "load_sub_studies", "default_studies_dir", "FIXED_KEYS"]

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


@dataclass(frozen=True)
class SweepData:
    """One finished sub-sweep: its study, resolved cell configs, per-vehicle arrays
    (cells, vehicles[, ...]) of ``samples.npz`` and per-cell margins (D-feasibility,
    feasibility; dimensionless), the wall time [s], compilations and whether it was reused."""

    name: str
    study: Study
    cfgs: list[CellConfig]
    arrays: dict[str, np.ndarray]
    d_margin: np.ndarray
    f_margin: np.ndarray
    wall_s: float = 0.0
    compilations: int = 0
    reused: bool = False

    @property
    def seed(self) -> int:
        """The study's seed."""
        return int(self.study.settings.seed)

    def ult(self, i: int) -> np.ndarray:
        """Window-max ‖e‖ [m] per vehicle of cell ``i``."""
        return np.asarray(self.arrays["ult"][i], float)

    def diverged(self, i: int) -> np.ndarray:
        """Diverged flag per vehicle of cell ``i``."""
        return np.asarray(self.arrays["diverged"][i], bool)

    def escape_level(self, i: int) -> float:
        """:func:`~.definitions.escape_level` [m] of cell ``i``."""
        return escape_level(self.cfgs[i])

    def lost(self, i: int) -> np.ndarray:
        """Lost flag per vehicle of cell ``i`` (:func:`~.definitions.lost_mask`)."""
        return lost_mask(self.diverged(i), self.ult(i), self.escape_level(i))

    def converge_level(self, i: int) -> float:
        """:func:`~.definitions.converge_level` [m] of cell ``i``."""
        return converge_level(self.cfgs[i])

    def converged(self, i: int) -> np.ndarray:
        """Converged flag per vehicle of cell ``i`` (:func:`~.definitions.converged_mask`)."""
        return converged_mask(self.diverged(i), self.ult(i), self.converge_level(i))

    def kept_ult(self, i: int) -> np.ndarray:
        """Window-max ‖e‖ [m] of the non-lost vehicles of cell ``i``."""
        return self.ult(i)[~self.lost(i)]

    def settling(self, i: int, *, engine: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Per-vehicle settling times [s] of ‖e‖ and of the orientation error (non-diverged).

        The last-exceedance grids are geometric (ratio r ≈ 1.12 for ‖e‖, ≈ 1.26 for θ̃) and
        ``settling_times`` reads the largest grid level ≤ factor × bound; with factor 1.1 < r
        that level can fall *below* the vehicle's own bound, which it then exceeds inside the
        window, giving a spurious late settling time (``engine=True`` reproduces that).  By
        default the factor is 1.1 r, i.e. the smallest grid level ≥ 1.1 × the bound: the time
        after which the error stays below a level in [1.1, 1.1 r] × its own bound."""
        ok = ~self.diverged(i)
        a = self.arrays
        if engine:
            fp = fa = SETTLE_FACTOR
        else:
            fp, fa = SETTLE_FACTOR * grid_ratio(a["thresholds"]), SETTLE_FACTOR * grid_ratio(a["angle_thresholds"])
        tp = settling_times(
            {"ult": a["ult"][i][ok], "last_exceed": a["last_exceed"][i][ok]}, a["thresholds"], factor=fp
        )
        tt = settling_times(
            {"ult": a["theta_max"][i][ok], "last_exceed": a["last_exceed_theta"][i][ok]},
            a["angle_thresholds"],
            factor=fa,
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
            "vehicles_per_cell": s.vehicles,
            "cells": len(self.cfgs),
            "duration_s": s.duration,
            "window_s": [s.transient, s.duration],
            "seed": s.seed,
            "swept": {k: list(v) for k, v in self.study.axes.items()},
        }
        base = self.cfgs[0]
        for k in self.fixed_keys():
            cond[k] = base.get(k)
        return cond


def default_studies_dir() -> Path:
    """``studies/theorem6`` of the source tree."""
    return Path(__file__).resolve().parents[3] / "studies" / "theorem6"


def load_sub_studies(
    *,
    quick: bool = False,
    vehicles: int | None = None,
    studies_dir: str | Path | None = None,
    names: Sequence[str] = STUDY_NAMES,
) -> dict[str, Study]:
    """The sub-studies :func:`run_sweeps` runs, by name (parsed and validated, nothing run)."""
    sdir = Path(studies_dir) if studies_dir is not None else default_studies_dir()
    return {name: load_study(sdir / f"{name}.toml", quick=quick, overrides={"vehicles": vehicles}) for name in names}


def run_sweeps(
    out: str | Path,
    *,
    quick: bool = False,
    vehicles: int | None = None,
    studies_dir: str | Path | None = None,
    names: Sequence[str] = STUDY_NAMES,
    log: Callable[[str], None] | None = None,
    keep_cells: bool = False,
    reuse: bool = False,
) -> dict[str, SweepData]:
    """Run every sub-study into ``out/sweeps/NAME`` with :func:`hovercraft_jax.study.sweep.run_study`
    and load its per-vehicle results; the ``cells/`` folders are deleted afterwards
    (``samples.npz`` holds the same data) unless ``keep_cells``.  ``reuse``: keep a
    finished sub-sweep whose ``study.toml`` matches the study exactly."""
    out = Path(out)
    data: dict[str, SweepData] = {}
    studies = load_sub_studies(quick=quick, vehicles=vehicles, studies_dir=studies_dir, names=names)
    for name, study in studies.items():
        folder = out / "sweeps" / name
        cfgs = study.cells()
        t0 = time.perf_counter()
        compilations = 0
        if (
            reuse
            and (folder / "samples.npz").exists()
            and (folder / "study.toml").exists()
            and same_study((folder / "study.toml").read_text(encoding="utf-8"), study)
        ):
            d_margin = np.array([cell_margin(c, study.settings) for c in cfgs])
            reused = True
        else:
            if folder.exists():
                shutil.rmtree(folder)
            res = run_study(study, folder)
            if not res.complete:
                raise RuntimeError(f"sweep {name} did not complete")
            d_margin = np.array([res.rows[i].d_margin for i in range(len(cfgs))])
            compilations = res.compilations
            reused = False
        wall = time.perf_counter() - t0
        with np.load(folder / "samples.npz") as z:
            arrays = {k: z[k] for k in z.files}
        if not keep_cells:
            shutil.rmtree(folder / "cells", ignore_errors=True)
        f_margin = np.array([cell_feasibility_margin(c, study.settings) for c in cfgs])
        data[name] = SweepData(
            name=name,
            study=study,
            cfgs=cfgs,
            arrays=arrays,
            d_margin=d_margin,
            f_margin=f_margin,
            wall_s=wall,
            compilations=compilations,
            reused=reused,
        )
        if log:
            log(
                f"sweep {name}: {len(cfgs)} cells x {study.settings.vehicles} vehicles in {wall:.1f} s"
                + (" (reused)" if reused else "")
            )
    return data
