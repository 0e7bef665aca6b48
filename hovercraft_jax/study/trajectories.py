"""References a study file can describe beyond the closed forms: waypoints, CSV samples and a
user's Python function (``reference.kind = "waypoints" | "csv" | "python"``, studies/README.md).

The construction is NumPy/SciPy work done once per reference; its result is the core pytree
:class:`~hovercraft_jax.core.reference.Spline` (or a
:class:`~hovercraft_jax.core.reference.FunctionReference`), which the simulation differentiates
by nested ``jvp`` like any other trajectory.

Waypoints: a quintic (C4) interpolating spline through the points by chord-length parameter
(periodic, so C4 across the seam, when ``closed``); then its arc length ``s(u)`` (Gauss-Legendre
quadrature), inverted by Newton's method at equally spaced ``s``; then a second quintic spline
``P(s)`` through the path at those points, so ``||P'(s)|| = 1`` up to the interpolation error
and ``p(t) = P(v t)`` runs at the constant speed ``v`` [m/s] (the spline's ``rate``).
CSV samples ``(t, x, y)``: a quintic smoothing spline in time (FITPACK, smoothing
``m sigma^2`` for the stated noise level ``sigma`` [m]; periodic when ``closed``).
"""

from __future__ import annotations

import dataclasses
import functools
import importlib.machinery
import importlib.util
import math
import sys
from pathlib import Path
from typing import Any

import jax
import numpy as np
from scipy.interpolate import BSpline, PPoly, make_interp_spline, make_splprep

from ..core.feasibility import d_feasibility_slack, reference_inputs
from ..core.params import VehicleParams
from ..core.reference import LISSAJOUS_MAX_HARMONIC, Lissajous, Spline, as_trajectory, lissajous_harmonics
from .schema import FUNCTION_SPEC, CellConfig, StudyError

__all__ = [
    "DEGREE",
    "spline_pytree",
    "spline_length",
    "at_mean_speed",
    "waypoint_path",
    "csv_samples",
    "csv_path",
    "parse_function_spec",
    "module_file",
    "load_function",
    "load_law",
    "path_speed_margin",
    "largest_feasible_speed",
    "resolve_files",
    "check_reference",
    "as_ppoly",
]

#: the polynomial degree of every spline built here (quintic: C4, what the flat map needs)
DEGREE = 5
#: arc-length spacing [m] of the constant-speed refit (at least 200, at most 4000 pieces)
ARC_STEP = 0.02
#: speeds per scan round of :func:`largest_feasible_speed` (one compiled shape)
_SCAN = 16
#: Gauss-Legendre nodes per interval of the arc-length quadrature
_GL = np.polynomial.legendre.leggauss(8)


def spline_pytree(
    spl: BSpline, lo: float, hi: float, *, rate: float = 1.0, offset: float = 0.0, closed: bool
) -> Spline:
    """The piecewise-polynomial form of the (vector-valued) B-spline ``spl`` on ``[lo, hi]``:
    one piece per knot interval, coefficients from the derivatives at each piece's left end
    (``c_j = P^(K-j)(x_i) / (K-j)!``)."""
    k = int(spl.k)
    knots = np.asarray(spl.t, float)
    breaks = np.unique(np.concatenate([[lo, hi], knots[(knots > lo) & (knots < hi)]]))
    left = breaks[:-1]
    coefs = np.stack([spl(left, nu=k - j) / math.factorial(k - j) for j in range(k + 1)], axis=1)
    return Spline(breaks=breaks, coefs=coefs, rate=rate, offset=offset, closed=closed)


def _interp(u: np.ndarray, pts: np.ndarray, closed: bool) -> BSpline:
    if closed:
        return make_interp_spline(u, np.vstack([pts, pts[:1]]), k=DEGREE, bc_type="periodic")
    # open: "natural" quintic ends, the 3rd and 4th derivatives vanish
    ends = [(3, np.zeros(2)), (4, np.zeros(2))]
    return make_interp_spline(u, pts, k=DEGREE, bc_type=(ends, ends))


def _arc_lengths(spl: BSpline, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Arc length of ``spl`` over each ``[a_i, b_i]`` (8-node Gauss-Legendre)."""
    nodes, weights = _GL
    x = (a[:, None] + b[:, None]) / 2 + (b - a)[:, None] / 2 * nodes[None, :]
    speed = np.linalg.norm(spl(x.ravel(), nu=1), axis=-1).reshape(x.shape)
    return (b - a) / 2 * (speed @ weights)


@functools.lru_cache(maxsize=64)
def _waypoint_spline(points: tuple[tuple[float, float], ...], closed: bool) -> Spline:
    pts = np.asarray(points, float)
    ring = np.vstack([pts, pts[:1]]) if closed else pts
    chord = np.linalg.norm(np.diff(ring, axis=0), axis=1)
    u_knots = np.concatenate([[0.0], np.cumsum(chord)])
    first = _interp(u_knots, pts, closed)
    # table of s(u): 64 sub-intervals per waypoint interval
    u_fine = np.concatenate([np.linspace(a, b, 65)[:-1] for a, b in zip(u_knots[:-1], u_knots[1:], strict=True)])
    u_fine = np.append(u_fine, u_knots[-1])
    s_fine = np.concatenate([[0.0], np.cumsum(_arc_lengths(first, u_fine[:-1], u_fine[1:]))])
    length = float(s_fine[-1])
    n = int(min(4000, max(200, round(length / ARC_STEP))))
    s = np.linspace(0.0, length, n + 1)
    # invert s(u): start from the table, then Newton on s(u) - s = 0 with ds/du = ||P'(u)||
    u = np.interp(s, s_fine, u_fine)
    for _ in range(4):
        j = np.clip(np.searchsorted(u_fine, u, side="right") - 1, 0, len(u_fine) - 2)
        err = s_fine[j] + _arc_lengths(first, u_fine[j], u) - s
        u = u - err / np.linalg.norm(first(u, nu=1), axis=-1)
    at_s = first(u)
    second = _interp(s, at_s[:-1] if closed else at_s, closed)
    return spline_pytree(second, 0.0, length, closed=closed)


def waypoint_path(points: Any, *, closed: bool) -> Spline:
    """The unit-speed C4 path through ``points`` (``[[x, y], ...]`` [m]): a :class:`Spline` in
    arc length [m] with ``rate = 1`` (set ``rate`` to the speed [m/s]; see the module text).
    Its length is ``breaks[-1]`` [m].

    A closed path through the corners of a 2 m square rounds them, so it is longer than 8 m:

    ```pycon
    >>> from hovercraft_jax.study.trajectories import waypoint_path
    >>> path = waypoint_path([[0, 0], [2, 0], [2, 2], [0, 2]], closed=True)
    >>> round(float(path.breaks[-1]), 3), path.rate
    (8.873, 1.0)

    ```
    """
    return _waypoint_spline(tuple((float(x), float(y)) for x, y in points), bool(closed))


def as_ppoly(spline: Spline) -> PPoly:
    """The SciPy :class:`~scipy.interpolate.PPoly` of a :class:`Spline`'s curve ``P`` (in its own
    parameter, float64; extrapolating beyond the breaks, no periodic wrap)."""
    return PPoly(np.moveaxis(np.asarray(spline.coefs, float), 1, 0), np.asarray(spline.breaks, float))


def spline_length(spline: Spline, *, parts: int = 4) -> float:
    """The length [m] of a :class:`Spline`'s curve ``P`` over ``[breaks[0], breaks[-1]]`` (one
    lap of a closed one), in float64: 8-node Gauss-Legendre on ``parts`` equal parts of
    every piece."""
    b = np.asarray(spline.breaks, float)
    lo = (b[:-1, None] + (b[1:] - b[:-1])[:, None] * np.arange(parts) / parts).ravel()
    hi = np.append(lo[1:], b[-1])
    return float(np.sum(_arc_lengths(as_ppoly(spline), lo, hi)))


def at_mean_speed(spline: Spline, speed: float) -> Spline:
    """A closed :class:`Spline` with its ``rate`` set so that its mean speed over one lap is
    ``speed`` [m/s]: a lap of length ``L`` (:func:`spline_length`) over the parameter period
    ``T`` takes ``T / rate`` seconds, so ``rate = speed T / L`` (the time axis rescaled; the
    curve and its start point kept)."""
    if not spline.closed:
        raise ValueError("at_mean_speed: allowed is a closed spline (an open path has no lap)")
    b = np.asarray(spline.breaks, float)
    return dataclasses.replace(spline, rate=float(speed) * float(b[-1] - b[0]) / spline_length(spline))


def csv_samples(path: str | Path, *, where: str) -> np.ndarray:
    """The ``(t, x, y)`` rows of a CSV file (an optional header line; comma separated), checked:
    at least ``DEGREE + 2`` rows, finite, ``t`` strictly increasing; every problem is one
    :class:`StudyError` line starting with ``where``."""
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except (OSError, ValueError) as exc:  # ValueError: not UTF-8, or a NUL in the name
        raise StudyError(f"{where}: cannot read {str(path)!r:.200}: {getattr(exc, 'strerror', None) or exc}") from None
    rows = []
    for n, line in enumerate(lines, 1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        cols = [c.strip() for c in line.split(",")]
        try:
            vals = [float(c) for c in cols]
        except ValueError:
            if not rows and n == 1:  # a header
                continue
            raise StudyError(f"{where}: {path} line {n}: {line.strip()!r}; allowed is three numbers t, x, y") from None
        if len(vals) != 3 or not all(math.isfinite(v) for v in vals):
            raise StudyError(f"{where}: {path} line {n}: {line.strip()!r}; allowed is three finite numbers t, x, y")
        rows.append(vals)
    data = np.asarray(rows, float).reshape(-1, 3)
    if len(data) < DEGREE + 2:
        raise StudyError(f"{where}: {path}: {len(data)} samples; allowed is at least {DEGREE + 2} rows t, x, y")
    if not np.all(np.diff(data[:, 0]) > 0):
        raise StudyError(f"{where}: {path}: column t is not strictly increasing; allowed is increasing times [s]")
    return data


@functools.lru_cache(maxsize=16)
def _csv_spline(path: str, mtime: float, closed: bool, sigma: float) -> Spline:
    data = csv_samples(path, where=path)
    t, xy = data[:, 0], data[:, 1:]
    if closed:  # the last row marks the period: its position is the first one's
        xy = np.vstack([xy[:-1], xy[:1]])
    spl, _ = make_splprep(
        [xy[:, 0], xy[:, 1]], u=t, k=DEGREE, s=len(t) * sigma**2, bc_type="periodic" if closed else None
    )
    coef = np.moveaxis(np.asarray(spl.c), 0, -1) if np.shape(spl.c)[0] == 2 else np.asarray(spl.c)
    spl = BSpline(spl.t, coef, DEGREE)
    return spline_pytree(spl, float(t[0]), float(t[-1]), offset=float(t[0]), closed=closed)


def csv_path(path: str | Path, *, closed: bool, smoothing: float = 0.0) -> Spline:
    """The C4 trajectory of the CSV samples ``(t, x, y)`` [s, m, m] of ``path``: a quintic
    smoothing spline in time (residual RMS about ``smoothing`` [m]; 0 interpolates), started at
    the first sample's time; ``closed``: periodic with period ``t[-1] - t[0]`` (the last row
    marks the period; its position is not used)."""
    p = Path(path)
    return _csv_spline(str(p), p.stat().st_mtime, bool(closed), float(smoothing))


def parse_function_spec(spec: str) -> tuple[str, str] | None:
    """``(module, attr)`` of ``"module:attr"`` (dotted names), or None when it is not one."""
    if not isinstance(spec, str) or not FUNCTION_SPEC.match(spec):
        return None
    mod, attr = spec.partition("@")[0].split(":")
    return mod, attr


def module_file(function_spec: str, base_dir: str | Path) -> Path | None:
    """The source file of the module of ``"module:attr"``, found WITHOUT executing it: the
    top-level package/module is looked up in ``base_dir`` first, then on ``sys.path``
    (:class:`importlib.machinery.PathFinder`), then the submodules below it by file name.
    None when it is not found or has no source file (a built-in or extension module)."""
    parsed = parse_function_spec(function_spec)
    if parsed is None:
        return None
    parts = parsed[0].split(".")
    spec = importlib.machinery.PathFinder.find_spec(parts[0], [str(base_dir), *sys.path])
    if spec is None or spec.origin is None:
        return None
    for sub in parts[1:]:
        locations = spec.submodule_search_locations
        if not locations:
            return None
        spec = importlib.machinery.PathFinder.find_spec(f"{spec.name}.{sub}", list(locations))
        if spec is None or spec.origin is None:
            return None
    origin = Path(spec.origin)
    return origin if origin.suffix == ".py" and origin.is_file() else None


@functools.lru_cache(maxsize=16)
def _load(mod: str, attr: str, base_dir: str, mtime: float) -> Any:
    path = list(sys.path)
    sys.path.insert(0, base_dir)  # for the module's own imports too
    try:
        spec = importlib.machinery.PathFinder.find_spec(mod, [base_dir, *path]) if "." not in mod else None
        if spec is not None and spec.loader is not None and spec.submodule_search_locations is None:
            # a top-level module file: load it from where it was found (not a same-named module imported before)
            module = importlib.util.module_from_spec(spec)
            sys.modules[mod] = module
            try:
                spec.loader.exec_module(module)
            except BaseException:
                sys.modules.pop(mod, None)
                raise
        else:
            module = importlib.import_module(mod)
    finally:
        sys.path[:] = path
    obj = module
    for name in attr.split("."):
        obj = getattr(obj, name)
    return obj


def load_function(function_spec: str, base_dir: str | Path, *, where: str) -> Any:
    """Import ``"module:attr"`` (``base_dir``, the study's folder, searched first) and return
    its object as a trajectory (:func:`~hovercraft_jax.core.reference.as_trajectory`) whose
    result has shape ``(2,)``.  The same module file gives the same object (so cells share a
    compilation).  Any failure (import error, missing attribute, not callable, wrong return
    shape, an exception inside the function) is one :class:`StudyError` line starting with
    ``where``."""
    parsed = parse_function_spec(function_spec)
    if parsed is None:
        raise StudyError(f"{where} = {function_spec!r}: allowed is 'module:attr'")
    src = module_file(function_spec, base_dir)
    mtime = src.stat().st_mtime if src is not None else 0.0
    try:
        obj = _load(parsed[0], parsed[1], str(Path(base_dir).resolve()), mtime)
    except Exception as exc:  # noqa: BLE001 - any failure of user code is one line
        raise StudyError(
            f"{where} = {function_spec!r}: cannot import: {type(exc).__name__}: {' '.join(str(exc).split())}"
        ) from None
    try:
        return as_trajectory(obj)
    except Exception as exc:  # noqa: BLE001
        raise StudyError(
            f"{where} = {function_spec!r}: {type(exc).__name__}: {' '.join(str(exc).split())}; "
            "allowed is a JAX function or pytree t -> (x, y) [m] (shape (2,))"
        ) from None


def load_law(controller: str, *, where: str) -> Any:
    """Import the plugin law of ``controller = "module:attr@STUDY"`` (the study's folder searched
    first, as :func:`load_function`); the same module file gives the same object.  An import
    failure is one :class:`StudyError` line starting with ``where``; what the object is checked
    for is :func:`~hovercraft_jax.core.law_check.validation_problem`'s."""
    spec, _, study = controller.partition("@")
    parsed = parse_function_spec(spec)
    if parsed is None:
        raise StudyError(f"{where} = {controller!r}: allowed is 'module:attr'")
    base = Path(study).parent if study else Path.cwd()
    src = module_file(spec, base)
    mtime = src.stat().st_mtime if src is not None else 0.0
    try:
        return _load(parsed[0], parsed[1], str(base.resolve()), mtime)
    except Exception as exc:  # noqa: BLE001 - any failure of user code is one line
        raise StudyError(
            f"{where} = {spec!r}: cannot import: {type(exc).__name__}: {' '.join(str(exc).split())}"
        ) from None


def _lap_margins(path: Spline, vehicle: VehicleParams, speeds: Any, family: Any, n_points: int) -> jax.Array:
    length = path.breaks[-1] - path.breaks[0]

    def margin(v: Any) -> Any:
        ref = Spline(breaks=path.breaks, coefs=path.coefs, rate=v, offset=path.offset, closed=path.closed)
        _, u1r, u2r = reference_inputs(ref, vehicle, horizon=length / v, n_points=n_points, family=family)
        return d_feasibility_slack(u1r, u2r, vehicle).min()

    return jax.vmap(margin)(speeds)


_lap_margins_jit = jax.jit(_lap_margins, static_argnames=("n_points",))


def path_speed_margin(
    path: Spline, vehicle: VehicleParams, speeds: Any, *, family: float = 1.0, n_points: int = 4001
) -> np.ndarray:
    """The D-feasibility margin (10) of the unit-speed ``path`` traversed at each of ``speeds``
    [m/s], over one traversal (``n_points`` equally spaced arc lengths; for a closed path one
    lap is every lap)."""
    speeds = jax.numpy.asarray(np.asarray(speeds, float))
    return np.asarray(_lap_margins_jit(path, vehicle, speeds, float(family), n_points=n_points))


def largest_feasible_speed(path: Spline, vehicle: VehicleParams, *, family: float = 1.0, rtol: float = 1e-4) -> float:
    """The largest speed ``v`` [m/s] such that every speed in ``(0, v]`` is D-feasible (margin
    of :func:`path_speed_margin` > 0) for the unit-speed ``path``: a scan of 16 speeds from
    0.01 to 10 m/s (geometric), then rounds of 16 equally spaced speeds between the last
    D-feasible speed and the first that is not, until that bracket is narrower than ``rtol``
    (relative); returns its D-feasible end.  10 m/s when the whole scan is D-feasible, 0 when
    even 0.01 m/s is not."""
    grid = np.geomspace(0.01, 10.0, _SCAN)
    m = path_speed_margin(path, vehicle, grid, family=family)
    bad = np.nonzero(~(m > 0))[0]
    if len(bad) == 0:
        return float(grid[-1])
    if bad[0] == 0:
        return 0.0
    lo, hi = float(grid[bad[0] - 1]), float(grid[bad[0]])
    while hi - lo > rtol * lo:
        mids = np.linspace(lo, hi, _SCAN + 2)[1:-1]
        mm = path_speed_margin(path, vehicle, mids, family=family)
        first = np.nonzero(~(mm > 0))[0]
        if len(first):
            hi = float(mids[first[0]])
            lo = float(mids[first[0] - 1]) if first[0] > 0 else lo
        else:
            lo = float(mids[-1])
    return lo


def resolve_files(cfg: CellConfig, study_path: str | Path) -> CellConfig:
    """``cfg`` with its reference's file names made absolute for the study file ``study_path``:
    ``reference.file`` relative to its folder, and ``reference.function`` suffixed with
    ``@STUDY_PATH`` (absolute; its folder is searched first when the module is imported, and
    errors name the file), and so is a plugin ``controller``.  Other kinds unchanged."""
    study = Path(study_path).resolve()
    if ":" in cfg.controller and "@" not in cfg.controller:
        cfg = dataclasses.replace(cfg, controller=f"{cfg.controller}@{study}")
    ref = cfg.reference
    if ref.kind == "csv" and ref.file:
        return dataclasses.replace(cfg, reference=dataclasses.replace(ref, file=str(study.parent / ref.file)))
    if ref.kind == "python" and ref.function and "@" not in ref.function:
        return dataclasses.replace(cfg, reference=dataclasses.replace(ref, function=f"{ref.function}@{study}"))
    return cfg


def check_reference(path: str, cfg: CellConfig, cell: str, given: dict[str, Any]) -> None:
    """The parse-time checks of a cell's reference (no user code runs): each kind has the keys
    it needs; ``fit_speed`` only with waypoints and not with a swept speed; ``speed`` (a mean
    speed over one period) not for a function or an open CSV path, and for a Lissajous only
    with a periodic ``wx : wy``; a CSV file is read and checked (:func:`csv_samples`).
    ``cfg`` is resolved (:func:`resolve_files`); ``given``: where each key the file sets is
    (dotted name -> ``"scenario"`` or ``"sweep"``)."""
    ref = cfg.reference

    def need(key: str, allowed: str) -> None:
        value = getattr(ref, key)
        if value in ("", ()):
            raise StudyError(
                f"{path}: reference.{key} = {list(value) if value == () else value!r}{cell}: allowed is {allowed} "
                f"(reference.kind = {ref.kind!r} needs it)"
            )

    if ref.kind == "waypoints":
        need("points", "a list of at least 3 [x, y] pairs [m]")
    elif ref.kind == "csv":
        need("file", "a CSV file of rows t, x, y [s, m, m] (relative to the study file)")
        csv_samples(ref.file, where=f"{path}: reference.file{cell}")
    elif ref.kind == "python":
        need("function", "'module:attr', a JAX function or pytree t -> (x, y) [m]")
    if ref.fit_speed and ref.kind != "waypoints":
        raise StudyError(
            f"{path}: reference.fit_speed = true{cell}: allowed is true only with reference.kind = 'waypoints' "
            f"(not {ref.kind!r})"
        )
    if ref.fit_speed and "reference.speed" in given:
        raise StudyError(
            f"{path}: {given['reference.speed']}.reference.speed: allowed is no reference.speed with "
            "reference.fit_speed = true (the fitted speed replaces it)"
        )
    if "reference.speed" in given:
        _check_mean_speed(f"{path}: {given['reference.speed']}.reference.speed = {ref.speed!r}{cell}", ref)


def _check_mean_speed(where: str, ref: Any) -> None:
    """``reference.speed`` is a mean speed over one period: refused for a kind without one."""
    if ref.kind == "python" or (ref.kind == "csv" and not ref.closed):
        what = "reference.kind = 'python'" if ref.kind == "python" else "an open CSV path (reference.closed = false)"
        raise StudyError(
            f"{where}: allowed is no reference.speed with {what}: it has no period to take a mean speed over "
            "(its own times are used)"
        )
    if ref.kind == "lissajous" and lissajous_harmonics(Lissajous(wx=ref.wx, wy=ref.wy)) is None:
        raise StudyError(
            f"{where}: reference.wx : reference.wy = {ref.wx!r} : {ref.wy!r}; allowed is a ratio p : q of integers "
            f"up to {LISSAJOUS_MAX_HARMONIC} with reference.speed (a periodic path has a mean speed)"
        )
