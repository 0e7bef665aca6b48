"""Sound interval arithmetic in float64, vectorised over NumPy arrays.

An :class:`FloatInterval` holds arrays ``lo <= hi``; every operation returns an interval that
contains the exact real result for every point of its operands (the *enclosure* property).
Soundness comes from outward rounding:

* ``+ - * /`` and ``sqrt`` are correctly rounded in IEEE 754 (round to nearest: within half an
  ulp of the exact value), so the computed end moved one float outward (``np.nextafter``)
  encloses the exact end;
* ``sin``, ``cos`` and ``exp`` are not correctly rounded: NumPy's float64 implementations are
  within :data:`TRANSCENDENTAL_ULPS` / 2 ulp of the exact value (its SIMD kernels state at most
  4 ulp; the enclosure tests check it against ``mpmath.iv``), so their ends move
  :data:`TRANSCENDENTAL_ULPS` floats outward;
* ``sin``/``cos`` of an interval take the ends' values and add ``+-1`` wherever a crest or trough
  *may* lie inside (the test is widened, so a rounding near a crest only adds the crest).

The operands are finite (a NaN or infinite end gives NaN or an unbounded result, never a
wrong one).  The same expressions that run on floats run on intervals (operators and the
module's :func:`isin`, :func:`icos`, :func:`isqrt`, :func:`iexp`, :func:`isqr`, which take floats too), so a
map written once serves for point simulation and for enclosure.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["FloatInterval", "TRANSCENDENTAL_ULPS", "isin", "icos", "isqrt", "iexp", "isqr", "ihull", "mean_value"]

#: floats each end of ``sin``, ``cos`` and ``exp`` moves outward: twice NumPy's stated 4-ulp bound
TRANSCENDENTAL_ULPS = 8
_TWO_PI = 2.0 * np.pi
#: relative slack of the crest test of :func:`isin`/:func:`icos` (a crest within it counts as inside)
_CREST_SLACK = 1e-9


def _down(x: np.ndarray, n: int = 1) -> np.ndarray:
    for _ in range(n):
        x = np.nextafter(x, -np.inf)
    return x


def _up(x: np.ndarray, n: int = 1) -> np.ndarray:
    for _ in range(n):
        x = np.nextafter(x, np.inf)
    return x


@dataclass(frozen=True)
class FloatInterval:
    """The closed interval(s) ``[lo, hi]`` (float64 arrays of one shape; a scalar is shape ``()``).

    ```pycon
    >>> x = FloatInterval(1.0, 2.0)
    >>> y = x * x - x  # the dependency effect: [1 - 2, 4 - 1], wider than the range [0, 2]
    >>> bool(y.lo <= -1.0 and y.hi >= 3.0), bool(y.contains(0.0))
    (True, True)

    ```
    """

    lo: Any
    hi: Any
    #: NumPy defers to this class's operators (``array + interval`` is an interval, not an object array)
    __array_ufunc__ = None

    def __post_init__(self) -> None:
        lo, hi = np.broadcast_arrays(np.asarray(self.lo, np.float64), np.asarray(self.hi, np.float64))
        if np.any(lo > hi):
            raise ValueError("FloatInterval: allowed is lo <= hi")
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)

    @staticmethod
    def point(x: Any) -> FloatInterval:
        """The degenerate interval ``[x, x]`` of floats ``x`` (exact: no rounding)."""
        return FloatInterval(x, x)

    @property
    def shape(self) -> tuple[int, ...]:
        return self.lo.shape

    @property
    def width(self) -> np.ndarray:
        """``hi - lo``, rounded up (an upper bound on the width)."""
        return _up(self.hi - self.lo)

    @property
    def mid(self) -> np.ndarray:
        """A float inside the interval, near its centre."""
        return np.clip(self.lo + 0.5 * (self.hi - self.lo), self.lo, self.hi)

    def contains(self, x: Any) -> np.ndarray:
        """Whether each float of ``x`` lies in the interval."""
        x = np.asarray(x, np.float64)
        return (self.lo <= x) & (x <= self.hi)

    def __getitem__(self, index: Any) -> FloatInterval:
        return FloatInterval(self.lo[index], self.hi[index])

    def __neg__(self) -> FloatInterval:
        return FloatInterval(-self.hi, -self.lo)

    def __add__(self, other: Any) -> FloatInterval:
        o = _as_interval(other)
        return FloatInterval(_down(self.lo + o.lo), _up(self.hi + o.hi))

    __radd__ = __add__

    def __sub__(self, other: Any) -> FloatInterval:
        o = _as_interval(other)
        return FloatInterval(_down(self.lo - o.hi), _up(self.hi - o.lo))

    def __rsub__(self, other: Any) -> FloatInterval:
        return _as_interval(other) - self

    def __mul__(self, other: Any) -> FloatInterval:
        o = _as_interval(other)
        p = np.stack([self.lo * o.lo, self.lo * o.hi, self.hi * o.lo, self.hi * o.hi])
        return FloatInterval(_down(p.min(axis=0)), _up(p.max(axis=0)))

    __rmul__ = __mul__

    def __truediv__(self, other: Any) -> FloatInterval:
        o = _as_interval(other)
        spans_zero = (o.lo <= 0.0) & (o.hi >= 0.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            q = np.stack([self.lo / o.lo, self.lo / o.hi, self.hi / o.lo, self.hi / o.hi])
        lo = np.where(spans_zero, -np.inf, _down(q.min(axis=0)))
        hi = np.where(spans_zero, np.inf, _up(q.max(axis=0)))
        return FloatInterval(lo, hi)

    def __rtruediv__(self, other: Any) -> FloatInterval:
        return _as_interval(other) / self

    def __pow__(self, n: int) -> FloatInterval:
        """``x ** n`` for an integer ``n >= 0`` (even powers through :func:`isqr`: never negative)."""
        if not isinstance(n, (int, np.integer)) or n < 0:
            raise ValueError(f"FloatInterval ** {n!r}: allowed is an integer >= 0")
        if n == 0:
            return FloatInterval.point(np.ones(self.shape))
        if n % 2 == 0:
            return isqr(self ** (n // 2))
        return self * self ** (n - 1) if n > 1 else self


def _as_interval(x: Any) -> FloatInterval:
    return x if isinstance(x, FloatInterval) else FloatInterval.point(x)


def ihull(a: FloatInterval, b: FloatInterval) -> FloatInterval:
    """The smallest interval holding both ``a`` and ``b``."""
    return FloatInterval(np.minimum(a.lo, b.lo), np.maximum(a.hi, b.hi))


def isqr(x: Any) -> Any:
    """``x ** 2``: of an interval, ``[0, max]`` where it holds 0 (tighter than ``x * x``)."""
    if not isinstance(x, FloatInterval):
        return np.square(x)
    a, b = x.lo * x.lo, x.hi * x.hi
    zero = (x.lo <= 0.0) & (x.hi >= 0.0)
    return FloatInterval(np.where(zero, 0.0, _down(np.minimum(a, b))), _up(np.maximum(a, b)))


def isqrt(x: Any) -> Any:
    """The square root (of an interval: of its non-negative part; correctly rounded, one ulp out)."""
    if not isinstance(x, FloatInterval):
        return np.sqrt(x)
    return FloatInterval(np.maximum(_down(np.sqrt(np.maximum(x.lo, 0.0))), 0.0), _up(np.sqrt(x.hi)))


def iexp(x: Any) -> Any:
    """The exponential (increasing: its ends' values, :data:`TRANSCENDENTAL_ULPS` out)."""
    if not isinstance(x, FloatInterval):
        return np.exp(x)
    lo = np.maximum(_down(np.exp(x.lo), TRANSCENDENTAL_ULPS), 0.0)
    return FloatInterval(lo, _up(np.exp(x.hi), TRANSCENDENTAL_ULPS))


def _may_hold(x: FloatInterval, phase: float) -> np.ndarray:
    """Whether ``[lo, hi]`` may hold a point ``phase + 2 pi k`` (widened: a rounding can only add one)."""
    t_lo = (x.lo - phase) / _TWO_PI
    t_hi = (x.hi - phase) / _TWO_PI
    slack = _CREST_SLACK * (1.0 + np.maximum(np.abs(t_lo), np.abs(t_hi)))
    return np.floor(t_hi + slack) >= np.ceil(t_lo - slack)


def _periodic(x: FloatInterval, f: Any, crest: float, trough: float) -> FloatInterval:
    """``f`` (sin or cos) over each interval: the ends' values, with +1 where a crest and -1 where a
    trough may lie inside, :data:`TRANSCENDENTAL_ULPS` out and within [-1, 1]."""
    a, b = f(x.lo), f(x.hi)
    lo = _down(np.minimum(a, b), TRANSCENDENTAL_ULPS)
    hi = _up(np.maximum(a, b), TRANSCENDENTAL_ULPS)
    whole = ~(x.width < _TWO_PI)
    lo = np.where(whole | _may_hold(x, trough), -1.0, np.maximum(lo, -1.0))
    hi = np.where(whole | _may_hold(x, crest), 1.0, np.minimum(hi, 1.0))
    return FloatInterval(lo, hi)


def isin(x: Any) -> Any:
    """The sine [rad] (of an interval: a sound enclosure of its range)."""
    return _periodic(x, np.sin, np.pi / 2, -np.pi / 2) if isinstance(x, FloatInterval) else np.sin(x)


def icos(x: Any) -> Any:
    """The cosine [rad] (of an interval: a sound enclosure of its range)."""
    return _periodic(x, np.cos, 0.0, np.pi) if isinstance(x, FloatInterval) else np.cos(x)


def mean_value(f: Any, jacobian: Any, box: list[FloatInterval]) -> list[FloatInterval]:
    """The mean-value form of a map ``f`` (list of floats or intervals -> list of them) on ``box``
    (one interval per input): ``f(m) + J(box) (box - m)`` per output, with ``m`` the box's
    midpoint evaluated in interval arithmetic (so its rounding is enclosed too) and
    ``jacobian(box)`` (rows of intervals, one per output) an enclosure of the Jacobian over the
    box.  Its excess over the exact range shrinks with the square of the box's width (that of the
    natural extension ``f(box)``, where a variable repeats, only linearly), so on small boxes it
    wins where ``f`` has dependencies; the caller intersects the two.

    ```pycon
    >>> f = lambda z: [z[0] * z[0] - z[0]]
    >>> jac = lambda z: [[2.0 * z[0] - 1.0]]
    >>> (y,) = mean_value(f, jac, [FloatInterval(0.9, 1.1)])  # the range is [-0.09, 0.11]
    >>> bool(y.lo <= -0.09 and y.hi >= 0.11 and y.hi - y.lo < 0.25), float(f([FloatInterval(0.9, 1.1)])[0].width) > 0.4
    (True, True)

    ```
    """
    m = [FloatInterval.point(b.mid) for b in box]
    fm = f(m)
    J = jacobian(box)
    out = []
    for i, row in enumerate(J):
        acc = _as_interval(fm[i])
        for j, dj in enumerate(row):
            acc = acc + _as_interval(dj) * (box[j] - m[j])
        out.append(acc)
    return out
