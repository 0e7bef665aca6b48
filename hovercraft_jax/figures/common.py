"""The figures' common ground (matplotlib): :func:`save` (atomic PNG at 120 dpi, tight box),
:func:`use_agg` and the sweep plots.  Every function takes NumPy data and a path, writes one
PNG, and returns the path.

Importing this module leaves matplotlib's backend alone (a notebook keeps its own); the
command line calls :func:`use_agg` before it draws."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import FuncFormatter

from ..util.io import atomic_write_with

__all__ = [
    "plt",
    "use_agg",
    "save",
    "NOT_D_FEASIBLE",
    "shade_not_d_feasible",
    "UltimateData",
    "BoundCurves",
    "ultimate_vs_axis",
    "error_bands",
    "sample_paths",
    "plain_ticks",
    "joined_families",
]


def use_agg() -> None:
    """Draw off-screen with the Agg backend (the command line's choice, made before drawing)."""
    plt.switch_backend("Agg")


def save(fig: Any, path: str | Path) -> Path:
    """Save ``fig`` atomically as PNG and close it."""
    path = Path(path)
    atomic_write_with(path, lambda tmp: fig.savefig(tmp, format="png", dpi=120, bbox_inches="tight"))
    plt.close(fig)
    return path


def _cell_spans(x: np.ndarray, log_x: bool) -> tuple[np.ndarray, np.ndarray]:
    """Left and right edges of each cell's stretch of the x axis: halfway (geometrically on a
    log axis) to its neighbours, half a gap beyond the ends."""
    x = np.asarray(x, float)
    order = np.argsort(x)
    xs = np.log(x[order]) if log_x else x[order]
    if xs.size == 1:
        half = np.asarray([0.5 if log_x else max(abs(xs[0]) * 0.05, 0.5)])
        mids_lo, mids_hi = xs - half, xs + half
    else:
        mid = (xs[1:] + xs[:-1]) / 2
        mids_lo = np.concatenate([[xs[0] - (mid[0] - xs[0])], mid])
        mids_hi = np.concatenate([mid, [xs[-1] + (xs[-1] - mid[-1])]])
    if log_x:
        mids_lo, mids_hi = np.exp(mids_lo), np.exp(mids_hi)
    lo, hi = np.empty_like(x), np.empty_like(x)
    lo[order], hi[order] = mids_lo, mids_hi
    return lo, hi


#: the shading of cells whose nominal reference is not D-feasible
NOT_D_FEASIBLE = {"color": "0.55", "alpha": 0.18, "lw": 0, "label": "not D-feasible (margin <= 0)"}


def shade_not_d_feasible(
    axs: Any, x: np.ndarray, margin: np.ndarray, *, log_x: bool = False, legend: bool = True
) -> int:
    """Shade on every axes of ``axs`` the stretch of each cell with ``margin <= 0`` (with one
    legend entry when ``legend``); returns the number of shaded cells."""
    x, margin = np.asarray(x, float), np.asarray(margin, float)
    lo, hi = _cell_spans(x, log_x)
    if x.size > 1:  # within the data: a span past the last cell would widen the axis beyond it
        lo, hi = np.maximum(lo, x.min()), np.minimum(hi, x.max())
    bad = np.flatnonzero(margin <= 0)
    for ax in np.atleast_1d(axs):
        for n, i in enumerate(bad):
            first = n == 0 and legend
            ax.axvspan(lo[i], hi[i], **(NOT_D_FEASIBLE if first else {**NOT_D_FEASIBLE, "label": None}))
    return int(bad.size)


def plain_ticks(ax: Any, axis: str = "y") -> None:
    """Label a log axis of ``ax`` in plain numbers (``0.3``, not ``3×10⁻¹``): every decade, and the
    minor ticks at 2, 3 and 5 times a decade (more would run into each other)."""

    def minor(v: float, _: Any) -> str:
        mantissa = round(v / 10 ** np.floor(np.log10(v)), 6) if v > 0 else 0.0
        return f"{v:g}" if mantissa in (2.0, 3.0, 5.0) else ""

    target = ax.yaxis if axis == "y" else ax.xaxis
    target.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    target.set_minor_formatter(FuncFormatter(minor))


def joined_families(
    xs: Mapping[str, np.ndarray], *arrays: Mapping[str, Any]
) -> tuple[np.ndarray, list[str], list[dict[str, Any]]] | None:
    """A zipped sweep's one-point families joined into one curve: where every family of ``xs``
    (label -> x values) holds one point and there are several, (x sorted, the families' labels in
    that order, each mapping of ``arrays`` (label -> array, or -> dict of arrays or of (low, high)
    pairs) joined over the families in that order, key ``""``); None otherwise."""
    if len(xs) < 2 or any(np.size(v) != 1 for v in xs.values()):
        return None
    labels = sorted(xs, key=lambda k: float(np.ravel(xs[k])[0]))
    x = np.asarray([float(np.ravel(xs[k])[0]) for k in labels])

    def join(parts: list[Any]) -> Any:
        first = parts[0]
        if isinstance(first, Mapping):
            return {key: join([p[key] for p in parts]) for key in first}
        if isinstance(first, tuple):
            return tuple(join([p[n] for p in parts]) for n in range(len(first)))
        return np.concatenate([np.ravel(np.asarray(p, float)) for p in parts])

    joined = [None if a is None else {"": join([a[k] for k in labels])} for a in arrays]
    return x, labels, joined


class UltimateData(Protocol):
    """The ultimate-bound figure's data (:class:`BoundCurves`, or the study layer's
    ``UltimateSeries``, read by attribute)."""

    @property
    def x(self) -> np.ndarray: ...
    @property
    def xlabel(self) -> str: ...
    @property
    def xs(self) -> Mapping[str, np.ndarray] | None: ...
    @property
    def series(self) -> Mapping[str, Mapping[str, np.ndarray]]: ...
    @property
    def margin(self) -> Mapping[str, np.ndarray] | None: ...
    @property
    def diverged(self) -> Mapping[str, np.ndarray] | None: ...
    @property
    def log_x(self) -> bool: ...
    @property
    def log_y(self) -> bool: ...
    @property
    def breakdown(self) -> Mapping[str, float] | None: ...
    @property
    def ci(self) -> Mapping[str, Mapping[str, tuple[np.ndarray, np.ndarray]]] | None: ...
    @property
    def ci_conf(self) -> float: ...


@dataclass(frozen=True)
class BoundCurves:
    """The data of :func:`ultimate_vs_axis`: ``series``: label -> {"p50", "p90", "max"} arrays
    [m] over ``x`` (or over ``xs[label]``: one family per value of the other axes), drawn against
    an axis named ``xlabel``; ``margin``: label -> D-feasibility margin, drawn on its own panel
    below (zero: the D-feasibility edge), and cells with margin <= 0 are shaded on both panels;
    ``diverged``: label -> diverged fraction, cells with any divergence are marked with a red
    cross and annotated; ``breakdown``: label -> x value of the breakdown, drawn as a vertical
    dash-dot line; ``ci``: label -> {"p50", "p90"} -> (low, high) arrays [m], confidence
    intervals (level ``ci_conf``) drawn as shaded bands in the series' colour (p50 darker; a NaN
    end leaves a gap: too few vehicles for the interval); ``log_x``/``log_y``: log axes."""

    x: np.ndarray
    series: Mapping[str, Mapping[str, np.ndarray]]
    xlabel: str
    margin: Mapping[str, np.ndarray] | None = None
    diverged: Mapping[str, np.ndarray] | None = None
    log_x: bool = False
    log_y: bool = False
    breakdown: Mapping[str, float] | None = None
    xs: Mapping[str, np.ndarray] | None = None
    ci: Mapping[str, Mapping[str, tuple[np.ndarray, np.ndarray]]] | None = None
    ci_conf: float = 0.95


def ultimate_vs_axis(data: UltimateData, out: str | Path, *, title: str = "") -> Path:
    """Ultimate-bound quantiles (p50 solid, p90 dashed, max dotted) against a swept value, with
    the overlays of ``data`` (:class:`BoundCurves`).  A zipped sweep (every family one point,
    :func:`joined_families`) is drawn as one curve against ``x`` with each point annotated by
    its family's label (the other axes' values)."""
    series, margin, diverged, ci, breakdown = data.series, data.margin, data.diverged, data.ci, data.breakdown
    x_of = {label: np.asarray((data.xs or {}).get(label, data.x)) for label in series}
    joined = joined_families(x_of, series, margin, diverged, ci)
    point_labels: list[str] = []
    if joined is not None:
        xj, point_labels, (series, margin, diverged, ci) = joined
        x_of, breakdown = {"": xj}, None
    if margin is not None:
        fig, (ax, axm) = plt.subplots(2, 1, figsize=(8.5, 6.0), sharex=True, height_ratios=[3, 1], layout="constrained")
    else:
        fig, ax = plt.subplots(figsize=(8.5, 4.8), layout="constrained")
        axm = None
    for j, (label, q) in enumerate(series.items()):
        _family(ax, x_of[label], q, label, j, ci=None if ci is None else ci.get(label), ci_conf=data.ci_conf)
        if diverged is not None:
            _mark_diverged(ax, x_of[label], q, np.asarray(diverged[label]))
    _annotate_points(ax, list(x_of.get("", ())), series.get("", {}).get("max", ()), point_labels)
    _mark_breakdowns(ax, breakdown or {}, list(series))
    _log_axes(ax, log_x=data.log_x, log_y=data.log_y)
    ax.set_ylabel("ultimate error bound ||e|| [m]")
    ax.grid(alpha=0.3)
    if axm is not None:
        _margin_panel(ax, axm, x_of, series, margin, log_x=data.log_x)
        axm.set_xlabel(data.xlabel)
    else:
        ax.set_xlabel(data.xlabel)
    # outside the axes, so no curve is hidden
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7)
    ax.set_title(title)
    return save(fig, out)


def _annotate_points(ax: Any, xs: list[float], ys: Any, labels: list[str]) -> None:
    """Write a zipped sweep's family label above each of its points (``ys``: the max curve [m]),
    on a white ground: a segment of the family may run behind the text."""
    for k, (xi, yi, text) in enumerate(zip(xs, ys, labels, strict=False)):
        ax.annotate(
            text,
            (xi, yi),
            textcoords="offset points",
            xytext=(0, 7),
            # the end points' text inside the axes
            ha="left" if k == 0 else ("right" if k == len(xs) - 1 else "center"),
            fontsize=7,
            color="0.25",
            bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.85},
        )
    if labels:
        ax.margins(y=0.12)  # room for the top point's text inside the axes


def _mark_breakdowns(ax: Any, breakdown: Mapping[str, float], labels: list[str]) -> None:
    """A vertical dash-dot line at each family's breakdown level, in the family's colour."""
    for label, xb in breakdown.items():
        if np.isfinite(xb):
            ax.axvline(xb, color=f"C{labels.index(label)}", ls="-.", lw=1.0, label=f"breakdown {label}: {xb:g}".strip())


def _log_axes(ax: Any, *, log_x: bool, log_y: bool) -> None:
    """Log scales where asked, labelled in plain numbers (:func:`plain_ticks`)."""
    if log_x:
        ax.set_xscale("log")
        plain_ticks(ax, "x")
    if log_y:
        ax.set_yscale("log")
        plain_ticks(ax, "y")


def _family(
    ax: Any, x: np.ndarray, q: Mapping[str, np.ndarray], label: str, j: int, *, ci: Any, ci_conf: float
) -> None:
    """One family's quantile curves (colour ``C{j}``) and its interval bands."""
    c = f"C{j}"
    ax.plot(x, q["p50"], "-o", color=c, ms=3, label=f"p50 {label}".strip())
    ax.plot(x, q["p90"], "--", color=c, label=f"p90 {label}".strip())
    ax.plot(x, q["max"], ":", color=c, label=f"max {label}".strip())
    for name, alpha in (("p50", 0.3), ("p90", 0.15)):
        if ci is not None and name in ci:
            low, high = (np.asarray(v, float) for v in ci[name])
            # one legend entry per quantile (the colours already name the families)
            tag = f"{name} {100 * ci_conf:g} % CI (shaded)" if j == 0 else "_nolegend_"
            ax.fill_between(x, low, high, color=c, alpha=alpha, lw=0, label=tag)


def _mark_diverged(ax: Any, x: np.ndarray, q: Mapping[str, np.ndarray], d: np.ndarray) -> None:
    """A red cross and the diverged percentage at each cell with a diverged vehicle."""
    hit = d > 0
    if not np.any(hit):
        return
    top = q["max"]
    ymark = np.where(np.isfinite(top), top, np.nanmax(top) if np.any(np.isfinite(top)) else 1.0)
    ax.plot(x[hit], np.asarray(ymark)[hit], "x", color="red", ms=9, mew=2)
    for xi, yi, di in zip(x[hit], np.asarray(ymark)[hit], d[hit], strict=True):
        ax.annotate(
            f"{100 * di:.0f}% div", (xi, yi), textcoords="offset points", xytext=(3, 5), fontsize=7, color="red"
        )


def _margin_panel(
    ax: Any,
    axm: Any,
    x_of: Mapping[str, np.ndarray],
    series: Mapping[str, Mapping[str, np.ndarray]],
    margin: Mapping[str, np.ndarray],
    *,
    log_x: bool,
) -> None:
    """The D-feasibility margin panel below the bound, and the shading of non-D-feasible cells."""
    many = len(margin) > 1
    bad = {label: np.asarray(mg, float) <= 0 for label, mg in margin.items()}
    same = len({(tuple(x_of[k]), tuple(b)) for k, b in bad.items()}) == 1
    for j, (label, mg) in enumerate(margin.items()):
        axm.plot(x_of[label], mg, "-o", color=f"C{j}" if many else "0.3", ms=2.5, lw=1.0)
    if same:  # one set of non-D-feasible cells: shade their stretch of the x axis on both panels
        first = next(iter(margin))
        shade_not_d_feasible([ax, axm], x_of[first], margin[first], log_x=log_x)
    else:  # families differ: shade each family's band (p50 to max) over its non-D-feasible cells
        for j, (label, q) in enumerate(series.items()):
            if np.any(bad[label]):
                ax.fill_between(
                    x_of[label],
                    q["p50"],
                    q["max"],
                    where=bad[label],
                    color=f"C{j}",
                    alpha=0.3,
                    hatch="//",
                    lw=0,
                    label=f"not D-feasible (margin <= 0) {label}".strip(),
                )
        axm.axhspan(min(axm.get_ylim()[0], -1e-3), 0.0, color="0.55", alpha=0.18, lw=0)
    axm.axhline(0.0, color="k", lw=0.8, ls="-")
    axm.annotate(
        "D-feasibility edge (margin 0)",
        (0.01, 0.0),
        xycoords=("axes fraction", "data"),
        xytext=(0, 3),
        textcoords="offset points",
        fontsize=7,
    )
    axm.set_ylabel("D-feasibility\nmargin (rel.)")
    axm.grid(alpha=0.3)


def error_bands(
    t: np.ndarray, traces: Mapping[str, np.ndarray], out: str | Path, *, title: str = "", log_y: bool = True
) -> Path:
    """Median and 90 % band (5th-95th percentile) of ||e(t)|| across vehicles (Fig. 10), as small
    multiples: one panel per label (median line over its lighter band, and the other panels'
    medians thin in their own panels' colours, named in the legend), sharing both axes; a log
    axis is labelled in plain numbers.

    ``t`` [s]; ``traces``: label -> (vehicles, samples) array [m] (NaN after a divergence)."""
    n = len(traces)
    fig, axs = plt.subplots(
        n, 1, figsize=(7.5, 1.2 + 2.0 * n), sharex=True, sharey=True, squeeze=False, layout="constrained"
    )
    stats = {label: np.nanpercentile(tr, [5, 50, 95], axis=0) for label, tr in traces.items()}
    colour = {label: f"C{j}" for j, label in enumerate(stats)}
    for ax, (label, (lo, med, hi)) in zip(axs[:, 0], stats.items(), strict=True):
        ax.fill_between(t, lo, hi, color=colour[label], alpha=0.2, lw=0, label="90 % band (5th-95th percentile)")
        ax.plot(t, med, color=colour[label], lw=1.8, label=f"median, {label}")
        for other, (_, med_o, _) in stats.items():
            if other != label:
                ax.plot(t, med_o, color=colour[other], lw=0.8, ls="--", alpha=0.8, label=f"median, {other}")
        if log_y:
            ax.set_yscale("log")
            plain_ticks(ax, "y")
        ax.set_ylabel("||e(t)|| [m]")
        ax.set_title(label, fontsize=9, loc="left")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper right", ncol=2)
    axs[-1, 0].set_xlabel("t [s]")
    fig.suptitle(title)
    return save(fig, out)


def sample_paths(paths: Mapping[str, tuple[np.ndarray, np.ndarray]], out: str | Path, *, title: str = "") -> Path:
    """Vehicle paths beside their reference (Fig. 9).  ``paths``: label -> (X (n, samples, 2) [m],
    p_ref (samples, 2) [m])."""
    n = len(paths)
    cols = min(n, 4)
    rows = int(np.ceil(n / cols))
    fig, axs = plt.subplots(rows, cols, figsize=(3.8 * cols, 3.8 * rows), squeeze=False, layout="constrained")
    for j, (ax, (label, (X, pref))) in enumerate(zip(axs.flat, paths.items(), strict=False)):
        ax.plot(pref[:, 0], pref[:, 1], "k--", lw=1.0, label="reference")
        for v in range(X.shape[0]):
            ax.plot(X[v, :, 0], X[v, :, 1], lw=0.7, label="vehicles" if v == 0 else None)
            ax.plot(X[v, :1, 0], X[v, :1, 1], "o", ms=3, color=ax.lines[-1].get_color())
        ax.set_aspect("equal")
        ax.set_title(label, fontsize=9)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        if j == 0:
            ax.legend(fontsize=7, loc="upper right")
    for ax in list(axs.flat)[n:]:
        ax.axis("off")
    fig.suptitle(title)
    return save(fig, out)
