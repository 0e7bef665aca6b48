"""The enclosure check of the interval primitives against ``mpmath.iv`` (113-bit interval
arithmetic, which shares nothing with NumPy's rounding or libm): on random boxes, every
operation's result must contain mpmath's enclosure of the exact range, and the exact value at a
random point of the box.

``python -m tests.analyses.certify_enclosure N [SEED]`` runs it on N boxes and prints one line
per operation (``results/certify/interval_enclosure.txt`` is the log of a 10^6-box run); the
suite runs it on 10^4 (``tests/analyses/test_certify_interval.py``)."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from mpmath import iv, mp

from hovercraft_jax.analyses.certify import interval as I
from hovercraft_jax.analyses.certify.interval import FloatInterval

#: mpmath's working precision [bits]: far beyond float64's 53, so its enclosures are tight
PREC = 113


def random_boxes(rng: np.random.Generator, n: int, *, max_abs: float = 100.0) -> FloatInterval:
    """``n`` boxes: centres of magnitude 1e-3 .. ``max_abs`` (either sign, a tenth of them 0),
    widths 1e-12 .. 10 (log-uniform; a tenth of them points)."""
    mag = np.exp(rng.uniform(np.log(1e-3), np.log(max_abs), n)) * rng.choice([-1.0, 1.0], n)
    mag[rng.random(n) < 0.1] = 0.0
    width = np.exp(rng.uniform(np.log(1e-12), np.log(10.0), n))
    width[rng.random(n) < 0.1] = 0.0
    lo = mag - width / 2
    return FloatInterval(lo, np.maximum(lo + width, lo))


def _points(rng: np.random.Generator, x: FloatInterval) -> np.ndarray:
    """A float inside each box."""
    return np.clip(x.lo + rng.random(x.shape) * (x.hi - x.lo), x.lo, x.hi)


#: name -> (arity, our operation, mpmath's on intervals or points, the boxes' domain)
OPS: dict[str, tuple[int, Callable[..., FloatInterval], Callable[..., Any], str]] = {
    "add": (2, lambda a, b: a + b, lambda a, b: a + b, "any"),
    "sub": (2, lambda a, b: a - b, lambda a, b: a - b, "any"),
    "mul": (2, lambda a, b: a * b, lambda a, b: a * b, "any"),
    "div": (2, lambda a, b: a / b, lambda a, b: a / b, "any"),
    "sqr": (1, I.isqr, lambda a: a**2, "any"),
    "cube": (1, lambda a: a**3, lambda a: a**3, "any"),
    "sqrt": (1, I.isqrt, lambda a: iv.sqrt(a) if isinstance(a, iv.mpf) else mp.sqrt(a), "nonnegative"),
    "exp": (1, I.iexp, lambda a: iv.exp(a) if isinstance(a, iv.mpf) else mp.exp(a), "small"),
    "sin": (1, I.isin, lambda a: iv.sin(a) if isinstance(a, iv.mpf) else mp.sin(a), "any"),
    "cos": (1, I.icos, lambda a: iv.cos(a) if isinstance(a, iv.mpf) else mp.cos(a), "any"),
}


def _operands(rng: np.random.Generator, n: int, domain: str, arity: int) -> list[FloatInterval]:
    boxes = [random_boxes(rng, n, max_abs=30.0 if domain == "small" else 100.0) for _ in range(arity)]
    if domain == "nonnegative":  # the same widths about |centre|, cut at 0
        boxes = [
            FloatInterval(np.maximum(np.abs(b.mid) - (b.hi - b.lo) / 2, 0.0), np.abs(b.mid) + (b.hi - b.lo) / 2)
            for b in boxes
        ]
    return boxes


def failures(
    op: Callable[..., FloatInterval], mp_op: Callable[..., Any], boxes: list[FloatInterval], points: list[np.ndarray]
) -> tuple[int, int]:
    """(boxes whose result misses mpmath's enclosure of the range, boxes whose result misses the
    exact value at the point) for ``op`` on ``boxes``."""
    out = op(*boxes)
    lo, hi = out.lo.tolist(), out.hi.tolist()
    ends = [(b.lo.tolist(), b.hi.tolist()) for b in boxes]
    pts = [p.tolist() for p in points]
    miss_range = miss_point = 0
    iv.prec, old = PREC, iv.prec
    with mp.workprec(PREC):
        for k in range(len(lo)):
            ours = iv.mpf([lo[k], hi[k]])
            args = [iv.mpf([e[0][k], e[1][k]]) for e in ends]
            miss_range += mp_op(*args) not in ours
            try:
                value = mp_op(*[mp.mpf(p[k]) for p in pts])
            except ZeroDivisionError:  # a point divisor of 0: no value to enclose
                continue
            miss_point += not (mp.mpf(lo[k]) <= value <= mp.mpf(hi[k]))
    iv.prec = old
    return miss_range, miss_point


def check(n: int, seed: int = 0, ops: dict[str, Any] | None = None) -> dict[str, tuple[int, int]]:
    """Every operation of ``ops`` (default :data:`OPS`) on ``n`` random boxes: name -> failures."""
    rng = np.random.default_rng(seed)
    result = {}
    for name, (arity, op, mp_op, domain) in (ops or OPS).items():
        boxes = _operands(rng, n, domain, arity)
        if name == "div":  # half the divisors moved off 0 (the others may hold it: an unbounded quotient)
            d, away = boxes[1], rng.random(n) < 0.5
            shift = np.where(away, np.abs(d.lo) + np.abs(d.hi) + 0.5, 0.0)
            boxes[1] = FloatInterval(d.lo + shift, d.hi + shift)
        result[name] = failures(op, mp_op, boxes, [_points(rng, b) for b in boxes])
    return result


def main(argv: list[str]) -> int:
    n = int(argv[0]) if argv else 10_000
    seed = int(argv[1]) if len(argv) > 1 else 0
    t0 = time.perf_counter()
    result = check(n, seed)
    for name, (r, p) in result.items():
        print(f"{name:5s} {n} boxes: {r} miss mpmath's range enclosure, {p} miss the exact value at a point")
    bad = sum(r + p for r, p in result.values())
    print(
        f"seed {seed}, mpmath {PREC}-bit intervals, {time.perf_counter() - t0:.0f} s: {'PASS' if bad == 0 else 'FAIL'}"
    )
    return int(bad > 0)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
