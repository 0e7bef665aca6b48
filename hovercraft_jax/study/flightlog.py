"""Flight logs: the CSV a camera tracker and the fan commands give, read and checked.

A log has the header ``t,x,y,theta,cs,cp`` (any column order; other columns are
ignored): time [s] on the control grid, the camera pose x, y [m] and heading theta
[rad] (wrapped or not), and the starboard / port fan commands ``cs, cp`` in
``{-1, 0, 1}`` held over ``[t, t + Ts)`` (Table 2's fan actions).

The period ``Ts`` is the median time step.  A step within 10 % of it is accepted as
regular; a longer step (dropped frames) splits the log into *segments*, each fitted or
replayed with its own initial state; a shorter or non-increasing step is an error, as
are a missing column, a non-number, a NaN, a command outside ``{-1, 0, 1}`` and fewer
than :data:`MIN_DURATION` seconds of segments in total.  Every error is one line
naming the file and the row (the file's line number, header = line 1).

The heading must be in radians.  Rule: unwrap it within each segment, take its change over
:data:`YAW_BASELINE` seconds (whole rows, at least one) at every row of every segment, and
refuse the log when the median of ``|change| / baseline`` exceeds
:data:`MAX_MEDIAN_YAW_RATE`.  A hovercraft's top yaw rate is ``F l / b_rot`` (6.7 rad/s for
MODEL.md's defaults), so a flight's median rate lies well below it; a heading in degrees
turns 180/pi = 57.3 times as fast, less what unwrapping with period 2 pi takes off its
steps above pi (``studies/logs/eight.csv``: 0.35 rad/s in radians, wrapped or not; 16.6 in
degrees, 16.2 wrapped to +-180).  The
baseline averages the camera's heading noise out of the rate (0.02 rad of noise over one
0.04 s step alone reads as 0.5 rad/s).
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..util.io import atomic_write_text
from .run_folder import csv_text
from .schema import StudyError

__all__ = [
    "COLUMNS",
    "PERIOD_TOLERANCE",
    "MIN_DURATION",
    "YAW_BASELINE",
    "MAX_MEDIAN_YAW_RATE",
    "LogError",
    "median_yaw_rate",
    "FlightLog",
    "read_log",
    "log_text",
    "write_log",
    "commands_of_forces",
]

#: the columns a log must have
COLUMNS = ("t", "x", "y", "theta", "cs", "cp")
#: a time step within this fraction of the median period is regular; a longer one is a gap
PERIOD_TOLERANCE = 0.10
#: fewest seconds of segments a log must hold
MIN_DURATION = 10.0
#: the heading's rate is taken over this time [s] (module docstring)
YAW_BASELINE = 0.5
#: a log whose median heading rate over YAW_BASELINE exceeds this [rad/s] is not in radians
#: (half a default craft's top yaw rate; a degrees log of the example flight reads 16.6)
MAX_MEDIAN_YAW_RATE = 3.0


class LogError(StudyError):
    """A flight log is unreadable or breaks a rule (one line: file, row, what is allowed)."""


@dataclass(frozen=True)
class FlightLog:
    """One checked log.

    path: the file; t (n,) [s]; pose (n, 3): x, y [m], theta [rad] unwrapped within each
    segment; commands (n, 2) int: (cs, cp) in {-1, 0, 1}; Ts [s]: the median period;
    segments: half-open row ranges ``(start, stop)`` of the regular stretches (split at gaps).
    """

    path: str
    t: np.ndarray
    pose: np.ndarray
    commands: np.ndarray
    Ts: float
    segments: tuple[tuple[int, int], ...]

    @property
    def stem(self) -> str:
        """The file name without its suffix (names the log's disturbance table)."""
        return Path(self.path).stem

    @property
    def duration(self) -> float:
        """Seconds covered by the segments: sum of rows x Ts."""
        return float(sum(stop - start for start, stop in self.segments) * self.Ts)


def _number(path: str, line: int, name: str, text: str) -> float:
    try:
        v = float(text)
    except (TypeError, ValueError):
        raise LogError(f"{path}: row {line}: {name} = {text!r}: allowed is a number") from None
    if not np.isfinite(v):
        raise LogError(f"{path}: row {line}: {name} = {text!r}: allowed is a finite number")
    return v


def parse_log(text: str, path: str = "<log>") -> FlightLog:
    """Check and read the CSV ``text`` of a log (see module docstring); ``path`` names it in errors."""
    reader = csv.reader(io.StringIO(text))
    header = next(reader, None)
    if header is None:
        raise LogError(f"{path}: row 1: the file is empty: allowed is a header {','.join(COLUMNS)}")
    names = [h.strip() for h in header]
    missing = [c for c in COLUMNS if c not in names]
    if missing:
        raise LogError(f"{path}: row 1: column {missing[0]!r} is missing: allowed is a header with {','.join(COLUMNS)}")
    col = {c: names.index(c) for c in COLUMNS}
    rows: list[list[float]] = []
    lines: list[int] = []
    for line, row in enumerate(reader, start=2):
        if not row or all(not cell.strip() for cell in row):
            continue
        if len(row) < len(names):
            raise LogError(f"{path}: row {line}: {len(row)} fields: allowed is {len(names)} (the header's)")
        values = [_number(path, line, c, row[col[c]].strip()) for c in COLUMNS]
        for c, v in zip(("cs", "cp"), values[4:], strict=True):
            if v not in (-1.0, 0.0, 1.0):
                raise LogError(f"{path}: row {line}: {c} = {row[col[c]].strip()}: allowed is -1, 0 or 1")
        rows.append(values)
        lines.append(line)
    if len(rows) < 2:
        raise LogError(f"{path}: row {len(rows) + 1}: {len(rows)} data rows: allowed is at least 2")
    data = np.asarray(rows, float)
    t = data[:, 0]
    dt = np.diff(t)
    bad = np.flatnonzero(dt <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        raise LogError(
            f"{path}: row {lines[i]}: t = {float(t[i])!r}: "
            f"allowed is a time after the previous row's {float(t[i - 1])!r}"
        )
    Ts = float(np.median(dt))
    short = np.flatnonzero(dt < (1 - PERIOD_TOLERANCE) * Ts)
    if short.size:
        i = int(short[0]) + 1
        raise LogError(
            f"{path}: row {lines[i]}: t = {float(t[i])!r}: allowed is a step within {PERIOD_TOLERANCE:.0%} of the "
            f"median period {Ts:g} s (this step is {dt[i - 1]:g} s): t must lie on a uniform grid"
        )
    cuts = [0, *(int(i) + 1 for i in np.flatnonzero(dt > (1 + PERIOD_TOLERANCE) * Ts)), len(t)]
    segments = tuple((a, b) for a, b in zip(cuts[:-1], cuts[1:], strict=True))
    pose = data[:, 1:4].copy()
    for a, b in segments:
        pose[a:b, 2] = np.unwrap(pose[a:b, 2])
    log = FlightLog(path=path, t=t, pose=pose, commands=data[:, 4:6].astype(np.int8), Ts=Ts, segments=segments)
    if log.duration < MIN_DURATION:
        raise LogError(
            f"{path}: row {lines[-1]}: {log.duration:g} s of log in {len(segments)} segment(s): "
            f"allowed is at least {MIN_DURATION:g} s"
        )
    rate = median_yaw_rate(log)
    if rate > MAX_MEDIAN_YAW_RATE:
        raise LogError(
            f"{path}: theta = a median heading rate of {rate:.3g} rad/s: allowed is a heading in radians, "
            f"median rate at most {MAX_MEDIAN_YAW_RATE:g} rad/s over {YAW_BASELINE:g} s (in degrees? "
            f"multiply the column by pi/180)"
        )
    return log


def median_yaw_rate(log: FlightLog) -> float:
    """The median |heading change| over :data:`YAW_BASELINE` (whole rows, at least one) divided by
    that time, over every row of every segment [rad/s] (0 when no segment has two rows)."""
    lag = max(1, int(round(YAW_BASELINE / log.Ts)))
    rates = []
    for a, b in log.segments:
        n = min(lag, b - a - 1)
        if n >= 1:
            th = log.pose[a:b, 2]
            rates.append(np.abs(th[n:] - th[:-n]) / (n * log.Ts))
    return float(np.median(np.concatenate(rates))) if rates else 0.0


def read_log(path: str | Path) -> FlightLog:
    """Read and check the log file ``path`` (see module docstring); a problem raises :class:`LogError`."""
    try:
        text = Path(path).read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise LogError(f"{path}: cannot be read: {exc.strerror if isinstance(exc, OSError) else exc}") from None
    return parse_log(text, str(path))


def log_text(t: Any, pose: Any, commands: Any) -> str:
    """The CSV text of a log: t (n,) [s], pose (n, 3) [m, m, rad], commands (n, 2) in {-1, 0, 1}."""
    t = np.asarray(t, float)
    pose = np.asarray(pose, float)
    cmd = np.asarray(commands)
    rows = ([float(t[i]), *(float(v) for v in pose[i]), int(cmd[i, 0]), int(cmd[i, 1])] for i in range(t.shape[0]))
    return csv_text(COLUMNS, rows)


def write_log(path: str | Path, t: Any, pose: Any, commands: Any) -> None:
    """Write a log file atomically (see :func:`log_text`)."""
    atomic_write_text(path, log_text(t, pose, commands))


def commands_of_forces(Fs: Any, Fp: Any) -> np.ndarray:
    """The fan commands (n, 2) in {-1, 0, 1} of the fan forces a run applied (their signs)."""
    return np.stack([np.sign(np.asarray(Fs)), np.sign(np.asarray(Fp))], axis=-1).astype(np.int8)
