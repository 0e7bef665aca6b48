"""Figures of the worst-case search, the baseline controllers and the general
trajectory (matplotlib, Agg).  Every function writes PNGs and returns their paths."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .common import plt, save
from .worstcase import worstcase_replot

__all__ = [
    "compare_studies",
    "general_figures",
    "feasible_regions",
    "reference_input_path",
    "bound_vs_axis_by_family",
]


def feasible_regions(ax: Any, vehicle: Any) -> None:
    """Draw on ``ax`` the feasible set (rotated square of fan forces in [-F_rev, F_fwd]) and
    the D-feasible box (10) in the (u1, u2) plane."""
    m, J, l = float(vehicle.m), float(vehicle.J), float(vehicle.l)
    Ff, Fr = float(vehicle.F_fwd), float(vehicle.F_rev)
    corners = [(Ff, Ff), (Ff, -Fr), (-Fr, -Fr), (-Fr, Ff), (Ff, Ff)]
    u1 = [(a + b) / m for a, b in corners]
    u2 = [(a - b) * l / J for a, b in corners]
    ax.fill(u1, u2, color="C2", alpha=0.12, label="feasible")
    ax.plot(u1, u2, "C2-", lw=1.0)
    U2 = min(Ff, Fr) * l / J
    bx = [-Fr / m, Ff / m, Ff / m, -Fr / m, -Fr / m]
    by = [-U2, -U2, U2, U2, -U2]
    ax.fill(bx, by, color="C0", alpha=0.15, label="D-feasible (10)")
    ax.plot(bx, by, "C0-", lw=1.0)
    cs = np.repeat([-1, 0, 1], 3)
    cp = np.tile([-1, 0, 1], 3)
    Fs = np.where(cs > 0, cs * Ff, cs * Fr)
    Fp = np.where(cp > 0, cp * Ff, cp * Fr)
    ax.plot((Fs + Fp) / m, (Fs - Fp) * l / J, "ks", ms=4, label="the nine fan actions")


def reference_input_path(
    paths: Mapping[str, tuple[np.ndarray, np.ndarray]], vehicle: Any, out: str | Path, *, title: str = ""
) -> Path:
    """Fig. 3/11 style: the reference's (u1r(t), u2r(t)) over the feasible and D-feasible
    regions.  ``paths``: label -> (u1r, u2r)."""
    fig, ax = plt.subplots(figsize=(6.5, 5.5))
    feasible_regions(ax, vehicle)
    for j, (label, (u1, u2)) in enumerate(paths.items()):
        u1, u2 = np.asarray(u1), np.asarray(u2)
        ax.plot(u1, u2, f"C{3 + j}-", lw=1.5, label=label)
        ax.plot(u1[:1], u2[:1], f"C{3 + j}o", ms=6)  # a circle's inputs are one point
    ax.axhline(0, color="0.6", lw=0.5)
    ax.axvline(0, color="0.6", lw=0.5)
    ax.set_xlabel("u1 [m/s²]")
    ax.set_ylabel("u2 [rad/s²]")
    ax.legend(fontsize=8, loc="lower left")
    ax.grid(alpha=0.3)
    ax.set_title(title)
    return save(fig, out)


def bound_vs_axis_by_family(
    x: np.ndarray,
    series: Mapping[str, Mapping[str, np.ndarray]],
    out: str | Path,
    *,
    xlabel: str,
    title: str = "",
    log_y: bool = False,
    log_x: bool = False,
) -> Path:
    """Ultimate bound p50 (solid, band p50-max shaded) against ``x`` for several families
    (a family's own ``"x"`` entry, if any, replaces ``x``)."""
    fig, ax = plt.subplots(figsize=(7.0, 4.5))
    for j, (label, q) in enumerate(series.items()):
        xq = q.get("x", x)
        ax.plot(xq, q["p50"], "-o", color=f"C{j}", ms=3, label=f"{label}: p50 (band to max)")
        ax.fill_between(xq, q["p50"], q["max"], color=f"C{j}", alpha=0.18)
        ax.plot(xq, q["max"], ":", color=f"C{j}", lw=0.8)
        if "p90" in q:
            ax.plot(xq, q["p90"], "--", color=f"C{j}", lw=1.0, label=f"{label}: p90")
    if log_y:
        ax.set_yscale("log")
    if log_x:
        ax.set_xscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("ultimate error bound [m]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title)
    return save(fig, out)


def _summary_rows(folder: Path) -> list[dict[str, str]]:
    import csv

    with open(folder / "summary.csv", newline="") as f:
        return list(csv.DictReader(f))


def compare_studies(
    folders: list[Path],
    labels: list[str],
    out: str | Path,
    *,
    x: str,
    title: str = "",
    where: Mapping[str, str] | None = None,
    log_y: bool = False,
) -> Path:
    """Ultimate bound against ``x`` of several sweep output folders (one family each), read
    from their summary.csv; ``where`` keeps only rows with these column values."""
    series = {}
    xs = None
    for folder, label in zip(folders, labels):
        rows = [r for r in _summary_rows(Path(folder)) if all(r.get(k) == v for k, v in (where or {}).items())]
        rows.sort(key=lambda r: float(r[x]))
        xs = np.asarray([float(r[x]) for r in rows])
        series[label] = {q: np.asarray([float(r[f"ultimate_{q}"]) for r in rows]) for q in ("p50", "p90", "max")}
        series[label]["x"] = xs
    return bound_vs_axis_by_family(xs, series, out, xlabel=x, title=title, log_y=log_y)


def general_figures(out: str | Path, *, duration: float = 80.0) -> list[Path]:
    """Figs. 3/11 and 12 for the figure-eight of MODEL.md §2 (``Lissajous()`` defaults):
    ``general_inputs.png`` ((u1r, u2r) over the feasible and D-feasible sets, with the
    circles R = 0.8 and 2 m at 0.5 m/s for comparison), ``tracking/`` (the paper law's
    noise-free run from the origin at rest, heading 0: the single-run figures) and
    ``general_error.png`` (||e(t)|| of that run for the three controllers)."""
    import jax.numpy as jnp

    from ..core.feasibility import d_feasibility_margin, feasibility_margin, reference_inputs
    from ..core.params import RunSettings, VehicleParams
    from ..core.reference import Circle, Lissajous
    from ..core.simulate import single_run
    from .common import single_run_figures

    out = Path(out)
    veh = VehicleParams()
    ref = Lissajous()
    horizon = 2 * np.pi / 0.25  # one full period of the figure-eight
    paths = {}
    _, u1, u2 = reference_inputs(ref, veh, horizon=horizon, n_points=1001)
    dm = float(d_feasibility_margin(ref, veh, horizon=horizon, n_points=1001))
    fm = float(feasibility_margin(ref, veh, horizon=horizon, n_points=1001))
    paths[f"figure-eight (feasibility margin {fm:.2f}, D-margin {dm:.2f})"] = (np.asarray(u1), np.asarray(u2))
    for R in (0.8, 2.0):
        _, c1, c2 = reference_inputs(Circle(radius=R, speed=0.5), veh, horizon=10.0, n_points=11)
        paths[f"circle R = {R:g} m, v = 0.5 m/s"] = (np.asarray(c1), np.asarray(c2))
    written = [
        reference_input_path(
            paths,
            veh,
            out / "general_inputs.png",
            title="Reference inputs over the feasible / D-feasible sets (Figs. 3, 11)",
        )
    ]
    X0 = jnp.zeros(6)
    errs = {}
    for c in ("paper", "nearest", "continuous"):
        cols = single_run(reference=ref, X0=X0, run=RunSettings(duration=duration, controller=c))
        errs[c] = (cols["t"], np.hypot(cols["x"] - cols["x_ref"], cols["y"] - cols["y_ref"]))
        if c == "paper":
            written += single_run_figures(cols, out / "tracking", title="(figure-eight, Fig. 12)")
    fig, ax = plt.subplots(figsize=(7, 3.8))
    for c, (t, e) in errs.items():
        ax.semilogy(
            t,
            np.maximum(e, 1e-6),
            lw=0.9,
            label=f"{c}: max over t >= {duration / 2:g} s = {e[t >= duration / 2].max():.3g} m",
        )
    ax.set_xlabel("t [s]")
    ax.set_ylabel("||e(t)|| [m]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("figure-eight, noise-free, start at the origin at rest")
    written.append(save(fig, out / "general_error.png"))
    return written


def main(argv: list[str] | None = None) -> int:
    """``python -m hovercraft_jax.figures.general general DIR`` or
    ``python -m hovercraft_jax.figures.general compare OUT.png X DIR=LABEL ... [--where COL=VAL]``."""
    import argparse

    p = argparse.ArgumentParser(prog="python -m hovercraft_jax.figures.general")
    sub = p.add_subparsers(dest="what", required=True)
    g = sub.add_parser("general", help="Figs. 11-12 of the figure-eight into DIR")
    g.add_argument("out", type=Path)
    w = sub.add_parser("worstcase", help="redraw a worst-case output folder's figures")
    w.add_argument("folder", type=Path)
    c = sub.add_parser("compare", help="ultimate bound vs X of several sweep folders")
    c.add_argument("out", type=Path)
    c.add_argument("x")
    c.add_argument("folders", nargs="+", metavar="DIR=LABEL")
    c.add_argument("--where", action="append", default=[], metavar="COL=VAL")
    c.add_argument("--title", default="")
    c.add_argument("--log-y", action="store_true")
    a = p.parse_args(argv)
    if a.what == "worstcase":
        worstcase_replot(a.folder)
        return 0
    if a.what == "general":
        a.out.mkdir(parents=True, exist_ok=True)
        general_figures(a.out)
        return 0
    pairs = [f.split("=", 1) for f in a.folders]
    where = dict(w.split("=", 1) for w in a.where)
    compare_studies(
        [Path(d) for d, _ in pairs], [lab for _, lab in pairs], a.out, x=a.x, title=a.title, where=where, log_y=a.log_y
    )
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
