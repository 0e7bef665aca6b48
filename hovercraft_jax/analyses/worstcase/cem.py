"""The cross-entropy method: maximisation of a batched score over R^D (NumPy only)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["CemSettings", "CemGeneration", "CEMResult", "cem", "stalled"]


@dataclass(frozen=True)
class CemSettings:
    """The search's budget and its distribution's rule: ``population`` vectors per generation,
    ``generations`` sampled generations, the top ``elite_frac`` of each its elite, the initial
    std ``sigma0`` (in units of z), the step ``smoothing`` of the mean and std toward the
    elite's (1: all the way) and the std's floor ``sigma_min``."""

    population: int = 128
    generations: int = 20
    elite_frac: float = 0.1
    sigma0: float = 1.0
    smoothing: float = 0.7
    sigma_min: float = 0.05


@dataclass(frozen=True)
class CemGeneration:
    """One generation of the search: ``best`` (best score so far), ``gen_max``, ``gen_p50``,
    ``gen_p99`` (of this generation's scores), ``sigma`` (mean search std after it),
    ``evals`` (scores computed so far)."""

    generation: int
    best: float
    gen_max: float
    gen_p50: float
    gen_p99: float
    sigma: float
    evals: int


@dataclass(frozen=True)
class CEMResult:
    """best_z (D,), best_score (the score's unit) and the per-generation history."""

    best_z: np.ndarray
    best_score: float
    history: tuple[CemGeneration, ...]


def _generation(g: int, best: float, s: np.ndarray, sigma: np.ndarray, evals: int) -> CemGeneration:
    return CemGeneration(
        generation=g,
        best=best,
        gen_max=float(s.max()),
        gen_p50=float(np.median(s)),
        gen_p99=float(np.quantile(s, 0.99)),
        sigma=float(sigma.mean()),
        evals=evals,
    )


def cem(
    score: Callable[[np.ndarray], np.ndarray],
    dim: int,
    settings: CemSettings = CemSettings(),
    *,
    seed: int = 0,
    mean0: Any = None,
    init_population: Any = None,
    callback: Callable[[int, np.ndarray, np.ndarray], None] | None = None,
    **fields: Any,
) -> CEMResult:
    """Cross-entropy maximisation of ``score`` (a batch (P, D) -> (P,) function) with ``settings``.

    Each generation samples ``population`` vectors from a diagonal Gaussian (the best
    vector so far replaces member 0 from the second generation on: elitism), scores
    them in one batch, and moves the mean and std toward those of the top
    ``elite_frac`` (``smoothing`` of the way; the std floored at ``sigma_min``).
    ``init_population`` (N, D), if given, is scored first as generation 0 (e.g. the
    Monte Carlo's random draws): its best member seeds the elitism only (the search
    distribution still starts at ``mean0``, ``sigma0``), so the result is never worse
    than that random sampling.  ``callback(generation, z, scores)`` sees every population.
    ``fields``: settings by name (``population=...``, the call form before
    :class:`CemSettings`), applied over ``settings``.
    """
    o = dataclasses.replace(settings, **fields) if fields else settings
    if o.population < 2 or o.generations < 1:
        raise ValueError("cem: allowed is population >= 2 and generations >= 1")
    rng = np.random.default_rng(seed)
    mean = np.zeros(dim) if mean0 is None else np.asarray(mean0, float).copy()
    sigma = np.full(dim, float(o.sigma0))
    n_elite = max(2, int(round(o.elite_frac * o.population)))
    best_z, best = mean.copy(), -np.inf
    history: list[CemGeneration] = []
    g0 = 0
    if init_population is not None:
        z = np.asarray(init_population, float)
        s = np.asarray(score(z), float)
        if callback is not None:
            callback(0, z, s)
        j = int(np.argmax(s))
        best, best_z = float(s[j]), z[j].copy()
        history.append(_generation(0, best, s, sigma, len(z)))
        g0 = 1
    for g in range(g0, g0 + o.generations):
        z = mean + sigma * rng.standard_normal((o.population, dim))
        if g > 0:
            z[0] = best_z
        s = np.asarray(score(z), float)
        if callback is not None:
            callback(g, z, s)
        order = np.argsort(-s)
        if s[order[0]] > best:
            best, best_z = float(s[order[0]]), z[order[0]].copy()
        elite = z[order[:n_elite]]
        mean = o.smoothing * elite.mean(axis=0) + (1 - o.smoothing) * mean
        sigma = np.maximum(o.smoothing * elite.std(axis=0) + (1 - o.smoothing) * sigma, o.sigma_min)
        history.append(_generation(g, best, s, sigma, (history[-1].evals if history else 0) + o.population))
    return CEMResult(best_z=best_z, best_score=best, history=tuple(history))


def stalled(history: Sequence[CemGeneration]) -> bool:
    """Whether a search ended where it started: at least one generation followed the first
    (the starting point: the seeding draws, or the first sampled generation) and none raised the
    best score above the first's (the best is kept by elitism, so it never falls)."""
    return len(history) >= 2 and not max(h.best for h in history[1:]) > history[0].best
