"""The search: CMA-ES (``cma``, pycma) over log-scaled gains, one batch per generation.

A candidate is a point ``x`` of the unit cube: gain ``j`` is
``exp(log low_j + x_j (log high_j - log low_j))`` (:class:`GainSpace`), so a step of the
search is a relative change of the gain and every gain's range weighs the same.  The score
is a batched function (candidates (P, D) in the cube -> :class:`Scores`); the search
minimises its penalised value.  NumPy and pycma only: the closed loop is in the score.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import cma
import numpy as np

__all__ = ["GainSpace", "Scores", "TuneGeneration", "SearchResult", "cmaes", "round_gains"]


@dataclass(frozen=True)
class GainSpace:
    """The tuned gains: ``names`` (D,), bounds ``low``/``high`` (D,) and the study's nominal
    gains ``nominal`` (D,) (the search starts there, clipped into the bounds)."""

    names: tuple[str, ...]
    low: tuple[float, ...]
    high: tuple[float, ...]
    nominal: tuple[float, ...]

    @property
    def dim(self) -> int:
        return len(self.names)

    def decode(self, x: np.ndarray) -> np.ndarray:
        """Gains (P, D) of cube points ``x`` (P, D) (clipped into the cube)."""
        lo, hi = np.log(np.asarray(self.low)), np.log(np.asarray(self.high))
        return np.exp(lo + np.clip(np.asarray(x, float), 0.0, 1.0) * (hi - lo))

    def encode(self, gains: np.ndarray) -> np.ndarray:
        """Cube points (P, D) of gains (P, D) (clipped into the bounds)."""
        lo, hi = np.log(np.asarray(self.low)), np.log(np.asarray(self.high))
        g = np.clip(np.asarray(gains, float), np.asarray(self.low), np.asarray(self.high))
        return (np.log(g) - lo) / (hi - lo)

    def x0(self) -> np.ndarray:
        """The cube point of the nominal gains (D,) (a nominal of 0 maps to the low bound)."""
        g = np.maximum(np.asarray(self.nominal, float), np.asarray(self.low))
        return self.encode(g[None])[0]


@dataclass(frozen=True)
class Scores:
    """A batch's scores: ``objective`` (P,) (the minimised statistic, NaN if undefined),
    ``feasible`` (P,) (the constraint holds) and ``penalised`` (P,) (what the search
    minimises: the objective where feasible, a penalty above every feasible value elsewhere)."""

    objective: np.ndarray
    feasible: np.ndarray
    penalised: np.ndarray


@dataclass(frozen=True)
class TuneGeneration:
    """One generation: ``best`` (best penalised score so far) and whether that candidate is
    feasible, the generation's ``feasible_frac``, ``evals`` (candidates scored so far),
    ``budget``, ``sigma`` (CMA-ES step after it), ``elapsed`` [s] and ``eta`` [s] (to the end
    of the budget, at the rate so far)."""

    generation: int
    best: float
    best_feasible: bool
    feasible_frac: float
    evals: int
    budget: int
    sigma: float
    elapsed: float
    eta: float


@dataclass(frozen=True)
class SearchResult:
    """The search: every candidate ``x`` (N, D) with its ``generation`` (N,) and ``scores``;
    the best candidate (lowest penalised score) ``best_x`` (D,), its index ``best``; the
    per-generation ``history``."""

    x: np.ndarray
    generation: np.ndarray
    scores: Scores
    best_x: np.ndarray
    best: int
    history: tuple[TuneGeneration, ...]


def cmaes(
    score: Callable[[np.ndarray], Scores],
    dim: int,
    *,
    x0: Sequence[float],
    budget: int,
    population: int | None = None,
    sigma0: float = 0.25,
    seed: int = 0,
    inject: Sequence[Sequence[float]] = (),
    progress: Callable[[TuneGeneration], None] | None = None,
) -> SearchResult:
    """Minimise ``score``'s penalised value over the unit cube ``[0, 1]^dim`` by CMA-ES
    (pycma, bounds handled by its boundary transformation), with exactly ``budget`` scored
    candidates: full generations of ``population`` (default pycma's ``4 + 3 ln dim``), then,
    if the budget is not a multiple, a last partial generation that is scored but not told.
    ``x0``: the start (the nominal gains); ``inject``: points put into the first generation
    (e.g. ``x0`` itself, so the nominal gains are always scored); ``progress`` sees each
    generation.  Deterministic for a given ``seed``."""
    if budget < 1:
        raise ValueError("cmaes: allowed is budget >= 1")
    opts = {"bounds": [0.0, 1.0], "seed": int(seed) + 1, "verbose": -9}
    if population is not None:
        opts["popsize"] = int(population)
    es = cma.CMAEvolutionStrategy(list(np.clip(np.asarray(x0, float), 0.0, 1.0)), float(sigma0), opts)
    lam = int(es.popsize)
    if inject:
        es.inject([list(np.clip(np.asarray(p, float), 0.0, 1.0)) for p in inject][:lam], force=True)
    xs: list[np.ndarray] = []
    gens: list[np.ndarray] = []
    objective: list[np.ndarray] = []
    feasible: list[np.ndarray] = []
    penalised: list[np.ndarray] = []
    history: list[TuneGeneration] = []
    t0 = time.perf_counter()
    evals, g = 0, 0
    best_val, best_idx = math.inf, 0
    while evals < budget:
        n = min(lam, budget - evals)
        asked = es.ask()
        x = np.clip(np.asarray(asked, float), 0.0, 1.0)[:n]
        s = score(x)
        if n == lam:
            es.tell(asked, [float(v) for v in s.penalised])
        j = int(np.argmin(s.penalised))
        if s.penalised[j] < best_val:
            best_val, best_idx = float(s.penalised[j]), evals + j
        xs.append(x)
        gens.append(np.full(n, g))
        objective.append(np.asarray(s.objective, float))
        feasible.append(np.asarray(s.feasible, bool))
        penalised.append(np.asarray(s.penalised, float))
        evals += n
        elapsed = time.perf_counter() - t0
        history.append(
            TuneGeneration(
                generation=g,
                best=best_val,
                best_feasible=bool(np.concatenate(feasible)[best_idx]),
                feasible_frac=float(np.mean(s.feasible)),
                evals=evals,
                budget=int(budget),
                sigma=float(es.sigma),
                elapsed=elapsed,
                eta=elapsed / evals * (budget - evals),
            )
        )
        if progress is not None:
            progress(history[-1])
        g += 1
    x_all = np.concatenate(xs)
    return SearchResult(
        x=x_all,
        generation=np.concatenate(gens),
        scores=Scores(np.concatenate(objective), np.concatenate(feasible), np.concatenate(penalised)),
        best_x=x_all[best_idx],
        best=best_idx,
        history=tuple(history),
    )


def round_gains(gains: np.ndarray, digits: int = 4) -> np.ndarray:
    """Gains rounded to ``digits`` significant digits (what ``tuned.toml`` holds, and what the
    validation runs, so the validated gains are exactly the written ones)."""
    g = np.asarray(gains, float)
    out = np.empty_like(g)
    for i, v in np.ndenumerate(g):
        out[i] = float(f"{v:.{digits}g}") if v != 0 else 0.0
    return out
