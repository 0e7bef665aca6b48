"""Sweeps: run every cell of a study, persist each finished cell, resume, write results.

Output folder layout::

    DIR/study.toml     the resolved study (what `verify` and `--resume` rebuild from)
    DIR/cells/NNNNN.npz per-vehicle results of each finished cell (atomic)
    DIR/summary.csv    one row per finished cell: swept values + SUMMARY_COLUMNS
    DIR/samples.npz    all cells' per-vehicle metrics and draws (written at the end)
    DIR/meta.json      versions, device, seed, git commit, wall time, compilations
    DIR/*.png          the study's figures

Each file is replaced atomically, so an interrupted run leaves every file valid and
``--resume`` recomputes only the cells without a cell file.
"""

from __future__ import annotations

import csv
import io
import json
import os
import platform
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .io import atomic_write_bytes, atomic_write_text
from .montecarlo import (DEFAULT_ANGLE_THRESHOLDS, DEFAULT_THRESHOLDS, GAIN_FIELDS, SUMMARY_COLUMNS,
                         VEHICLE_FIELDS, Cell, DrawSpec, run_cell, summarise_cell, trace_count)
from .study import Study, StudyError, load_study, parse_study, to_toml

__all__ = ["build_cell", "reference_from", "run_study", "run_cell_config", "summary_csv", "Progress", "cell_margin",
           "SweepResult", "cell_health", "load_output_study", "load_study", "parse_study"]


def reference_from(cfg: dict[str, Any]) -> Any:
    """The reference pytree of a resolved cell config."""
    from .reference import Circle, Lissajous

    if cfg["reference.kind"] == "circle":
        return Circle(radius=cfg["reference.radius"], speed=cfg["reference.speed"], cx=cfg["reference.cx"],
                      cy=cfg["reference.cy"], phase=cfg["reference.phase"])
    return Lissajous(ax=cfg["reference.ax"], ay=cfg["reference.ay"], wx=cfg["reference.wx"], wy=cfg["reference.wy"],
                     px=cfg["reference.px"], py=cfg["reference.py"], cx=cfg["reference.cx"], cy=cfg["reference.cy"])


def build_cell(cfg: dict[str, Any], settings: dict[str, Any]) -> Cell:
    """The :class:`Cell` pytree of one resolved cell config."""
    from .params import Gains, RunSettings, VehicleParams

    vehicle = VehicleParams(**{n: float(cfg[f"vehicle.{n}"]) for n in VEHICLE_FIELDS})
    gains = Gains(**{n: float(cfg[f"gains.{n}"]) for n in (*GAIN_FIELDS, "theta_max")})
    from .model import Actuator

    run = RunSettings(Ts=float(cfg["run.Ts"]), duration=float(settings["duration"]), substeps=int(cfg["run.substeps"]),
                      velocity=cfg["run.velocity"], family=float(cfg["run.family"]), controller=cfg["controller"])
    ideal = cfg["actuator.tau"] == 0 and cfg["actuator.delay"] == 0 and cfg["spread.fan_gain"] == 0
    actuator = None if ideal else Actuator(tau=float(cfg["actuator.tau"]), lag=cfg["actuator.tau"] > 0,
                                           delay=int(cfg["actuator.delay"]))
    draws = DrawSpec(
        noise=np.asarray(cfg["noise.weights"], float) * cfg["noise.level"],
        dist_level=np.asarray(cfg["disturbance.weights"], float) * cfg["disturbance.level"],
        dist_hold=float(cfg["disturbance.hold"]), f_min=float(cfg["disturbance.f_min"]),
        f_max=float(cfg["disturbance.f_max"]), init_offset=float(cfg["init.offset"]),
        init_heading=float(cfg["init.heading"]), init_velocity=float(cfg["init.velocity"]),
        gains=np.asarray([cfg[f"spread.{n}"] for n in GAIN_FIELDS], float),
        vehicle=np.asarray([cfg[f"spread.{n}"] for n in VEHICLE_FIELDS], float),
        rev_ratio=float(cfg["spread.rev_ratio"]), fan_tau=float(cfg["spread.fan_tau"]),
        fan_gain=float(cfg["spread.fan_gain"]), dist_model=cfg["disturbance.model"],
        gains_log=cfg["spread.gains_distribution"] == "loguniform",
    )
    return Cell(vehicle=vehicle, gains=gains, reference=reference_from(cfg), run=run, draws=draws,
                transient=float(settings["transient"]), cap=float(settings["cap"]),
                thresholds=np.asarray(DEFAULT_THRESHOLDS), angle_thresholds=np.asarray(DEFAULT_ANGLE_THRESHOLDS),
                actuator=actuator)


def cell_margin(cfg: dict[str, Any], settings: dict[str, Any]) -> float:
    """D-feasibility margin of the cell's nominal reference over the run's duration."""
    from .feasibility import d_feasibility_margin
    from .params import VehicleParams

    vehicle = VehicleParams(**{n: float(cfg[f"vehicle.{n}"]) for n in VEHICLE_FIELDS})
    n_points = int(min(4001, max(201, settings["duration"] / 0.05)))
    return float(d_feasibility_margin(reference_from(cfg), vehicle, horizon=float(settings["duration"]),
                                      n_points=n_points, family=float(cfg["run.family"])))


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return repr(v)
    return str(v)


def summary_csv(study: Study, rows: dict[int, dict[str, float]]) -> str:
    """summary.csv text: swept values (dotted names) then :data:`SUMMARY_COLUMNS`, finished cells only."""
    values = study.cell_values()
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow([*study.axes, *SUMMARY_COLUMNS])
    for i in sorted(rows):
        w.writerow([_fmt(values[i][a]) for a in study.axes] + [_fmt(rows[i][c]) for c in SUMMARY_COLUMNS])
    return buf.getvalue()


def _git_commit() -> str | None:
    try:
        here = Path(__file__).resolve().parent
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5)
        return out.stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        return None


def _git_dirty() -> bool | None:
    """Whether the package's git checkout has uncommitted changes to tracked files."""
    try:
        here = Path(__file__).resolve().parent
        out = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "."], cwd=here,
                             capture_output=True, text=True, timeout=5)
        return bool(out.stdout.strip()) if out.returncode == 0 else None
    except (OSError, subprocess.SubprocessError):
        return None


@dataclass
class Progress:
    """What the sweep reports after each chunk (the CLI draws the bar)."""

    cells_done: int
    cells_total: int
    vehicles_done: int
    vehicles_total: int
    elapsed: float
    cell: int


@dataclass
class SweepResult:
    complete: bool
    rows: dict[int, dict[str, float]]
    compilations: int
    wall_s: float
    #: per finished cell: vehicles, diverged (non-finite state or ||e|| > cap), nonfinite_metrics
    health: dict[int, dict[str, int]] = field(default_factory=dict)


def cell_health(res: dict[str, np.ndarray]) -> dict[str, int]:
    """Counts of one cell's vehicles: all, diverged (non-finite state or ||e|| > cap,
    frozen from then on), and with a non-finite stored metric (should be 0)."""
    div = np.asarray(res["diverged"], dtype=bool)
    bad = np.zeros(div.shape, bool)
    for k, v in res.items():
        if k == "trace" or not np.issubdtype(np.asarray(v).dtype, np.floating):
            continue  # the trace holds NaN after a divergence by design
        a = np.asarray(v)
        bad |= ~np.isfinite(a.reshape(a.shape[0], -1)).all(axis=1)
    return {"vehicles": int(div.size), "diverged": int(div.sum()), "nonfinite_metrics": int(bad.sum())}


def _npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return buf.getvalue()


def _cell_path(out: Path, i: int) -> Path:
    return out / "cells" / f"{i:05d}.npz"


def _load_cell(path: Path) -> dict[str, np.ndarray]:
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def run_cell_config(study: Study, i: int, cfg: dict[str, Any], *, chunk: int | None = None,
                    stop: Callable[[], bool] | None = None) -> dict[str, np.ndarray] | None:
    """Run cell ``i`` of ``study`` (config ``cfg``) and return its per-vehicle results."""
    s = study.settings
    cell = build_cell(cfg, s)
    trace_every = int(round(s["trace_dt"] / cfg["run.Ts"])) if s["trace_dt"] else 0
    return run_cell(cell, seed=s["seed"], cell_index=i, vehicles=s["vehicles"], chunk=chunk or s["chunk"],
                    trace_every=trace_every, stop=stop)


def run_study(study: Study, out: str | Path, *, resume: bool = False, chunk: int | None = None,
              progress: Callable[[Progress], None] | None = None, stop: Callable[[], bool] | None = None,
              figures: bool = True) -> SweepResult:
    """Run (or resume) ``study`` into folder ``out``.  ``stop()`` is polled between
    chunks; when it turns true the current cell is abandoned and every file stays valid."""
    import jax

    out = Path(out)
    resolved = to_toml(study)
    def same_results(text: str) -> str:  # the chunk size does not change any number
        return "\n".join(line for line in text.splitlines() if not line.startswith("chunk = "))

    if resume and (out / "study.toml").exists():
        if same_results((out / "study.toml").read_text()) != same_results(resolved):
            raise StudyError(f"{out / 'study.toml'}: the folder holds a different study; --resume needs the same "
                             "study file and options")
    out.mkdir(parents=True, exist_ok=True)
    (out / "cells").mkdir(exist_ok=True)
    for tmp in [*out.glob(".*.tmp"), *(out / "cells").glob(".*.tmp")]:  # left by a killed write
        tmp.unlink(missing_ok=True)
    if not resume:  # a fresh run never reuses another run's cells
        for old in [*(out / "cells").glob("*.npz"), out / "summary.csv", out / "samples.npz", out / "meta.json"]:
            old.unlink(missing_ok=True)
    atomic_write_text(out / "study.toml", resolved)
    s = study.settings
    cells = study.cells()
    n_cells = len(cells)
    t0 = time.perf_counter()
    compiles0 = trace_count()
    rows: dict[int, dict[str, float]] = {}
    results: dict[int, dict[str, np.ndarray]] = {}
    cell_times: dict[int, float] = {}
    for i, cfg in enumerate(cells):
        path = _cell_path(out, i)
        if path.exists():
            try:
                results[i] = _load_cell(path)
            except (OSError, ValueError, EOFError, KeyError):
                results.pop(i, None)  # unreadable: recompute
                continue
            want = np.dtype(jax.numpy.result_type(float))
            got = results[i]["ult"].dtype if "ult" in results[i] else None
            if got != want:
                raise StudyError(f"{path}: holds {got} results but this run computes {want}; allowed is resuming "
                                 "with the same precision (--x64 or not) as the run that wrote it")
    margins = [cell_margin(cfg, s) for cfg in cells]
    for i in results:
        rows[i] = _summary(results[i], cells[i], s, margins[i])
    done_vehicles = len(results) * s["vehicles"]
    total_vehicles = n_cells * s["vehicles"]
    complete = True
    for i, cfg in enumerate(cells):
        if i in results:
            continue
        tc = time.perf_counter()
        res = run_cell_config(study, i, cfg, chunk=chunk, stop=stop)
        if res is None:
            complete = False
            break
        cell_times[i] = time.perf_counter() - tc
        atomic_write_bytes(_cell_path(out, i), _npz_bytes(res))
        results[i] = res
        rows[i] = _summary(res, cfg, s, margins[i])
        atomic_write_text(out / "summary.csv", summary_csv(study, rows))
        done_vehicles += s["vehicles"]
        if progress:
            progress(Progress(len(results), n_cells, done_vehicles, total_vehicles, time.perf_counter() - t0, i))
        if stop is not None and stop():
            complete = len(results) == n_cells
            break
    atomic_write_text(out / "summary.csv", summary_csv(study, rows))
    wall = time.perf_counter() - t0
    compilations = trace_count() - compiles0
    meta = {
        "package": _package_version(),
        "jax": jax.__version__,
        "numpy": np.__version__,
        "python": platform.python_version(),
        "device": str(jax.devices()[0]),
        "backend": jax.default_backend(),
        "devices": len(jax.devices()),
        "x64": bool(jax.config.read("jax_enable_x64")),
        "seed": s["seed"],
        "git_commit": _git_commit(),
        "git_dirty": _git_dirty(),
        "wall_s": wall,
        "compilations": compilations,
        "cells": n_cells,
        "cells_done": len(results),
        "cells_computed_this_run": sorted(cell_times),
        "cell_wall_s": {str(k): v for k, v in cell_times.items()},
        "vehicles": s["vehicles"],
        "chunk": chunk or s["chunk"],
        "complete": complete and len(results) == n_cells,
        "cpu_count": os.cpu_count(),
        "health": {str(i): cell_health(results[i]) for i in sorted(results)},
    }
    atomic_write_text(out / "meta.json", json.dumps(meta, indent=2) + "\n")
    if meta["complete"]:
        atomic_write_bytes(out / "samples.npz", _npz_bytes(_stack_samples(study, results)))
        if figures:
            from .study_figures import study_figures

            study_figures(study, out, results, rows, margins)
    return SweepResult(complete=bool(meta["complete"]), rows=rows, compilations=compilations, wall_s=wall,
                       health={i: cell_health(results[i]) for i in sorted(results)})


def _summary(res: dict[str, np.ndarray], cfg: dict[str, Any], s: dict[str, Any], margin: float) -> dict[str, float]:
    return summarise_cell(res, thresholds=DEFAULT_THRESHOLDS, duration=float(s["duration"]),
                          transient=float(s["transient"]), d_margin=margin)


def _stack_samples(study: Study, results: dict[int, dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    keys = [k for k in results[0] if k != "trace"]
    arrays = {k: np.stack([results[i][k] for i in range(len(results))]) for k in keys}
    bands = [i for i in study.figures["bands"] if "trace" in results[i]]
    if bands:  # error traces only for the cells the band figure shows (they dominate the size)
        arrays["trace"] = np.stack([results[i]["trace"] for i in bands])
        arrays["trace_cells"] = np.asarray(bands)
    for name, vals in zip(study.axes, zip(*[[cv[a] for a in study.axes] for cv in study.cell_values()])):
        arrays[f"axis:{name}"] = np.asarray(vals)
    arrays["thresholds"] = np.asarray(DEFAULT_THRESHOLDS)
    arrays["angle_thresholds"] = np.asarray(DEFAULT_ANGLE_THRESHOLDS)
    return arrays


def _package_version() -> str:
    from . import __version__

    return __version__


def load_output_study(out: str | Path) -> Study:
    """The study stored in an output folder's ``study.toml``."""
    return load_study(Path(out) / "study.toml")

