"""Subset simulation (Au & Beck 2001) of a small exceedance probability ``P(g(z) > b)``,
``z ~ N(0, I_D)``, generic over a batched performance function ``g``.

Algorithm (:func:`subset_simulation`, with ``N`` samples per level and ``p0 = 0.1``):

- level 0: ``N`` independent standard-normal ``z`` (sample ``i`` from
  ``normal(fold_in(fold_in(key, 0), i))``) and their performances;
- level ``j >= 1``: the intermediate threshold ``b_j`` is the ``(1 - p0)`` quantile of
  level ``j - 1``'s performances (the midpoint of its ``p0 N``-th and ``p0 N + 1``-th largest
  values, or of the ``p0 N``-th and the next smaller distinct value where they tie: the
  fraction above is then ``>= p0`` and enters the estimate as counted); its ``Nc = p0 N``
  largest samples seed ``Nc`` Markov chains of length
  ``L = 1/p0`` (the seed first), which all move at once (one batched call of ``g`` per
  step): the preconditioned Crank–Nicolson proposal ``z' = sqrt(1 - beta^2) z + beta xi``,
  ``xi ~ N(0, I)`` (from ``fold_in(fold_in(fold_in(key, j), step), chain)``), is reversible
  for ``N(0, I)``, so it is accepted iff ``g(z') > b_j``;
- with a ``refresh`` move (study cells: :mod:`hovercraft_jax.analyses.tail.run`), steps
  ``1, 4, 7`` redraw the coordinates after the state's own cut (its first crossing: a
  Gibbs step that keeps ``g > b_j``) and steps ``2, 5, 8`` those after a random cut (a
  symmetric block proposal); the other steps are pCN;
- ``beta`` adapted after every pCN step of the chains (the population's acceptance rate
  ``a`` of that step, ``a* = 0.44``): ``beta <- clip(beta exp(2 (a - a*)), 0.001, 1)``,
  starting from ``beta0`` at level 1 and from the previous level's last value after that
  (each step is a valid move for the conditional law whatever beta; the rate of the
  high-dimensional noise sequences falls fast with the level, so it must follow quickly);
- stop after the level at which at least ``p0 N`` samples exceed ``target`` (the largest
  threshold asked), or after ``max_levels`` levels.

Estimate (:func:`tail_estimate`) for a threshold ``b``: with ``j`` the last level whose
intermediate threshold is ``<= b``, ``p_hat = prod_{l=1..j} P_l * P_b`` where ``P_l`` is the
fraction of level ``l - 1`` above ``b_l`` (``= p0`` without ties) and ``P_b`` the fraction of
level ``j`` above ``b`` (so one run answers every ``b``).  Coefficient of variation (Au &
Beck 2001, eqs. 27-30): ``cov^2 = sum_factors delta_f^2``, ``delta_f^2 = (1 - P)/(N P) (1 + gamma)``,
with ``gamma = 0`` at level 0 and, at an MCMC level, ``gamma = 2 sum_{k=1}^{L-1} (1 - k/L)
rho(k)``, ``rho(k)`` the lag-``k`` autocorrelation of the chains' indicators: the levels
taken as uncorrelated, which under-states the spread (measured: about 0.77 of it, and the
interval built on it covered 0.89 instead of 0.95).  The interval therefore uses Au &
Beck's bound for fully correlated levels, ``cov_bound = sum_f delta_f`` (the true cov lies
between the two): ``p_hat`` taken lognormal with mean ``p`` and that cov,
``s^2 = log(1 + cov_bound^2)``: ``[p_hat exp(s^2/2 - z s), p_hat exp(s^2/2 + z s)]``,
``z = Phi^-1((1 + conf)/2)`` (conservative: measured coverage about 0.99 at 0.95).  Where
no sample of level ``j`` exceeds ``b``: ``p_hat = 0``, ``cov = inf``, the interval
``[0, prod P_l * CP]`` with ``CP`` the Clopper–Pearson upper bound of 0 in ``N`` at
``(1 + conf)/2``.  The coverage is measured, not assumed
(:mod:`hovercraft_jax.analyses.tail.coverage`, ``tests/analyses/test_tail.py``, ``tail.json``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from scipy import stats as sps

from ...mc.stats import clopper_pearson_upper

__all__ = [
    "SubsetOptions",
    "SubsetRun",
    "TailEstimate",
    "subset_simulation",
    "tail_estimate",
    "replicate_estimate",
    "chain_gamma",
    "lognormal_interval",
    "TARGET_ACCEPTANCE",
]

#: the acceptance rate the per-level rule for beta steers toward
TARGET_ACCEPTANCE = 0.44
BETA_MIN, BETA_MAX = 1e-3, 1.0


@dataclass(frozen=True)
class SubsetOptions:
    """n: samples per level (a multiple of 1/p0); p0: level probability (1/p0 an integer);
    max_levels: at most this many levels (so ``p_hat >= p0^(max_levels-1) / n`` or 0);
    beta0: the pCN step of level 1; conf: the intervals' confidence."""

    n: int = 1000
    p0: float = 0.1
    max_levels: int = 10
    beta0: float = 0.5
    conf: float = 0.95

    def __post_init__(self) -> None:
        chain = 1.0 / self.p0
        if not (0 < self.p0 < 1 and abs(chain - round(chain)) < 1e-9 and round(chain) >= 2):
            raise ValueError(f"p0 = {self.p0!r}: allowed is 1/k for an integer k >= 2")
        if self.n < 2 * round(chain) or self.n % round(chain):
            raise ValueError(f"n = {self.n!r}: allowed is a multiple of 1/p0 = {round(chain)}, at least twice it")
        if self.max_levels < 1:
            raise ValueError(f"max_levels = {self.max_levels!r}: allowed is >= 1")
        if not 0 < self.beta0 <= 1:
            raise ValueError(f"beta0 = {self.beta0!r}: allowed is (0, 1]")
        if not 0 < self.conf < 1:
            raise ValueError(f"conf = {self.conf!r}: allowed is (0, 1)")

    @property
    def chains(self) -> int:
        """Chains per MCMC level, ``p0 n``."""
        return self.n // self.length

    @property
    def length(self) -> int:
        """Length of each chain, ``1/p0`` (the seed included)."""
        return round(1.0 / self.p0)


@dataclass(frozen=True)
class SubsetRun:
    """One subset simulation: ``g[0]`` (n,) the level-0 performances, ``g[j]`` (chains,
    length) level ``j``'s chains; ``thresholds[j-1]`` = ``b_j``; ``betas[j-1]``,
    ``acceptance[j-1]``: level ``j``'s first pCN step and its acceptance rate; ``simulations``:
    performance evaluations in all; ``seed_evaluations``: the extra ones per MCMC level
    (the seeds' ``aux`` where a ``refresh`` move is used)."""

    options: SubsetOptions
    g: tuple[np.ndarray, ...]
    thresholds: tuple[float, ...]
    betas: tuple[float, ...]
    acceptance: tuple[float, ...]
    simulations: int
    seed_evaluations: int = 0

    @property
    def levels(self) -> int:
        return len(self.g)


@dataclass(frozen=True)
class TailEstimate:
    """The estimate of ``P(g > threshold)`` (module docstring): p_hat, cov (levels
    uncorrelated), cov_bound (fully correlated), the interval (from cov_bound), levels used
    (``j + 1``) and the simulations of those levels (``n + j (n - chains)``)."""

    threshold: float
    p_hat: float
    cov: float
    cov_bound: float
    ci_low: float
    ci_high: float
    levels: int
    simulations: int


def chain_gamma(ind: Any) -> float:
    """Au & Beck's correlation factor ``gamma`` of indicator chains ``ind`` (chains, L)."""
    ind = np.asarray(ind, float)
    nc, L = ind.shape
    p = ind.mean()
    r0 = p * (1 - p)
    if r0 <= 0:
        return 0.0
    gamma = 0.0
    for k in range(1, L):
        rk = np.sum(ind[:, : L - k] * ind[:, k:]) / (nc * (L - k)) - p * p
        gamma += 2 * (1 - k / L) * rk / r0
    return float(gamma)


def lognormal_interval(p_hat: float, cov: float, conf: float) -> tuple[float, float]:
    """The interval of the module docstring for an estimate ``p_hat`` with coefficient of variation ``cov``."""
    s = math.sqrt(math.log1p(cov * cov))
    z = float(sps.norm.ppf(0.5 + conf / 2))
    return p_hat * math.exp(s * s / 2 - z * s), p_hat * math.exp(s * s / 2 + z * s)


def _factor_delta2(frac: float, n: int, gamma: float) -> float:
    return (1 - frac) / (n * frac) * (1 + gamma)


def tail_estimate(run: SubsetRun, threshold: float) -> TailEstimate:
    """The estimate of ``P(g > threshold)`` from ``run`` (module docstring)."""
    o = run.options
    b = float(threshold)
    j = sum(1 for t in run.thresholds if t <= b)
    prefix, deltas = 1.0, []
    for level in range(1, j + 1):  # factor P_l from level l - 1 above b_l
        g = run.g[level - 1]
        ind = g > run.thresholds[level - 1]
        frac = float(ind.mean())
        prefix *= frac
        deltas.append(_factor_delta2(frac, o.n, 0.0 if level == 1 else chain_gamma(ind)))
    ind = run.g[j] > b
    frac = float(ind.mean())
    sims = o.n + j * (o.n - o.chains + run.seed_evaluations)
    if frac == 0:
        upper = prefix * clopper_pearson_upper(0, o.n, conf=0.5 + o.conf / 2)
        return TailEstimate(b, 0.0, math.inf, math.inf, 0.0, upper, j + 1, sims)
    deltas.append(_factor_delta2(frac, o.n, 0.0 if j == 0 else chain_gamma(ind)))
    p_hat = prefix * frac
    cov = math.sqrt(sum(deltas))
    cov_bound = sum(math.sqrt(d) for d in deltas)
    lo, hi = lognormal_interval(p_hat, cov_bound, o.conf)
    return TailEstimate(b, p_hat, cov, cov_bound, lo, min(hi, 1.0), j + 1, sims)


@dataclass(frozen=True)
class _ChainMoves:
    """What every step of the chains does (hashable: compiled into their loop as a static
    argument): the performance ``perf(params, z, b) -> (g, aux)``, the optional block move
    ``refresh(params, z, cut, xi) -> z'``, ``length`` states per chain (the seed included) and
    the random cuts' range ``-1 .. cuts - 1``."""

    perf: Callable[..., Any]
    refresh: Callable[..., Any] | None
    length: int
    cuts: int = 0


@partial(jax.jit, static_argnames=("moves",))
def _chains(
    moves: _ChainMoves,
    params: Any,
    key: jax.Array,
    z0: jax.Array,
    g0: jax.Array,
    b: Any,
    beta: Any,
    first: Any,
) -> tuple[jax.Array, jax.Array, jax.Array, jax.Array]:
    """All chains at once: state 0 is ``(z0, g0)``; steps ``first .. length - 1`` each move
    every chain from its previous state (state 0 for step 0; row ``c`` of the normals
    ``xi`` from ``fold_in(fold_in(key, step), c)``), accepted where the performance is
    ``> b``: a pCN proposal ``sqrt(1 - beta^2) z + beta xi`` (then beta adapts, module
    docstring) or, where ``refresh`` is given, on steps ``1, 4, 7, ...`` ``refresh(params, z,
    aux, xi)`` (aux: the state's own cut, e.g. its first crossing) and on steps ``2, 5, 8,
    ...`` ``refresh(params, z, s, xi)`` with a cut ``s`` uniform on ``-1 .. cuts - 1``
    drawn independently of the state (so the block proposal is symmetric); ``perf``,
    ``refresh``, ``length`` and ``cuts`` are ``moves``'.
    Returns the states (length, chains, dim), performances and acceptances (length,
    chains) and the last beta.  With ``beta = 1``, ``b = -inf`` and ``first = 0`` the states
    are ``length`` batches of fresh independent samples (level 0)."""
    perf, refresh, length, cuts = moves.perf, moves.refresh, moves.length, moves.cuts
    nc, dim = z0.shape
    zs = jnp.broadcast_to(z0, (length, nc, dim))
    gs = jnp.broadcast_to(g0, (length, nc))
    accs = jnp.zeros((length, nc), jnp.bool_)
    b = jnp.asarray(b, g0.dtype)
    aux0 = None
    if refresh is not None:  # the seeds' aux at this level (not at level 0, first = 0)
        shape = jax.eval_shape(perf, params, z0, jnp.broadcast_to(b, (nc,)))[1]
        aux0 = jax.lax.cond(
            first == 1,
            lambda: perf(params, z0, jnp.broadcast_to(b, (nc,)))[1],
            lambda: jnp.zeros(shape.shape, shape.dtype),
        )

    def body(i: Any, carry: Any) -> Any:
        zs, gs, accs, beta, aux = carry
        prev = jnp.maximum(i - 1, 0)
        z, g = zs[prev], gs[prev]
        k = jax.random.fold_in(key, i)
        xi = jax.vmap(lambda c: jax.random.normal(jax.random.fold_in(k, c), (dim,), z.dtype))(jnp.arange(nc))
        pcn = jnp.sqrt(1 - beta * beta) * z + beta * xi
        use_refresh = (i % 3 != 0) & (refresh is not None) & (first == 1)
        zp = pcn
        if refresh is not None:
            cut = jax.random.randint(jax.random.fold_in(k, nc), (nc,), -1, max(cuts, 1)).astype(aux.dtype)
            own = jnp.where(aux >= 0, aux, cuts)  # no crossing recorded: nothing redrawn
            zp = jnp.where(use_refresh, refresh(params, z, jnp.where(i % 3 == 1, own, cut), xi), pcn)
        gp, auxp = perf(params, zp, jnp.broadcast_to(b, (nc,)))
        gp = gp.astype(g.dtype)
        acc = gp > b
        rate = jnp.mean(acc.astype(z.dtype))
        adapted = jnp.clip(beta * jnp.exp(2 * (rate - TARGET_ACCEPTANCE)), BETA_MIN, BETA_MAX).astype(z.dtype)
        beta = jnp.where(use_refresh, beta, adapted)
        if refresh is not None:
            aux = jnp.where(acc, auxp, aux)
        return (
            zs.at[i].set(jnp.where(acc[:, None], zp, z)),
            gs.at[i].set(jnp.where(acc, gp, g)),
            accs.at[i].set(acc),
            beta,
            aux,
        )

    zs, gs, accs, beta, _ = jax.lax.fori_loop(first, length, body, (zs, gs, accs, jnp.asarray(beta, z0.dtype), aux0))
    return zs, gs, accs, beta


def _performance_dtype(perf: Callable[..., Any], params: Any, nc: int, dim: int, dtype: Any) -> Any:
    """The dtype of the performances ``perf`` gives a batch of ``nc`` vectors (traced, not run)."""
    z, b = jax.ShapeDtypeStruct((nc, dim), dtype), jax.ShapeDtypeStruct((nc,), dtype)
    return jax.eval_shape(perf, params, z, b)[0].dtype


def _intermediate_threshold(g: np.ndarray, nc: int) -> tuple[np.ndarray, Any] | None:
    """The order of a level's performances ``g`` (largest first, stable: its ``nc`` seeds
    first) and the next intermediate threshold ``b_j`` (module docstring: the midpoint of the
    ``nc``-th largest value and the next smaller distinct one, in g's dtype so the host and
    device compare alike); ``None`` where no smaller value is left."""
    order = np.argsort(-g, kind="stable")
    top, rest = g[order[nc - 1]], g[order[nc:]]
    lower = rest[rest < top]  # ties (repeated chain states): the next distinct value below
    if lower.size == 0:
        return None
    return order, (top + lower.max()) / 2


def subset_simulation(
    perf: Callable[..., Any],
    params: Any,
    key: jax.Array,
    *,
    dim: int,
    target: float,
    options: SubsetOptions | None = None,
    refresh: Callable[..., Any] | None = None,
    cuts: int = 0,
    progress: Callable[[int, float, float, float], None] | None = None,
) -> SubsetRun:
    """Run subset simulation (module docstring) of ``perf(params, z, b) -> (g, aux)``: a batch
    of standard-normal vectors ``z`` (chains, dim) and the current level (chains,) -> their
    performances (chains,) and whatever ``refresh`` needs (e.g. a first-crossing time);
    every call has ``options.chains`` rows; ``perf`` and ``refresh`` (hashable, e.g.
    module-level functions) compile once, inside the chains' loop.  ``refresh(params, z,
    cut, xi) -> z'`` (optional): redraw from ``xi`` the coordinates after ``cut``; with the
    state's own ``aux`` as the cut it keeps ``g > b`` by construction, with a random cut
    (``-1 .. cuts - 1``) it is a symmetric block proposal; see :func:`_chains` for the
    schedule (the seeds' ``aux`` cost one more simulation of them per level).  ``target``:
    the largest threshold of interest.
    ``progress(level, b_j, beta, acceptance)`` after each level (level 0: ``b = -inf``)."""
    o = options or SubsetOptions()
    nc, L = o.chains, o.length
    dtype = jnp.result_type(float)
    g_dtype = _performance_dtype(perf, params, nc, dim, dtype)
    run = partial(_chains, _ChainMoves(perf, refresh, length=L, cuts=cuts), params)
    zs, gs, _, _ = run(
        jax.random.fold_in(key, 0),
        jnp.zeros((nc, dim), dtype),
        jnp.zeros((nc,), g_dtype),
        jnp.asarray(-jnp.inf, g_dtype),
        jnp.ones((), dtype),
        0,
    )
    z, g = zs.reshape(nc * L, dim), np.asarray(gs).reshape(-1)
    levels, thresholds, betas, accs = [g], [], [], []
    beta = float(o.beta0)
    extra = 0
    if progress is not None:
        progress(0, -math.inf, math.nan, math.nan)
    while len(levels) < o.max_levels and np.count_nonzero(g > target) < nc:
        j = len(levels)
        step = _intermediate_threshold(g, nc)
        if step is None:
            break
        order, b = step
        seeds = jnp.asarray(order[:nc])
        zs, gs, acc, beta_end = run(
            jax.random.fold_in(key, j),
            z[seeds],
            jnp.asarray(g[order[:nc]], g_dtype),
            jnp.asarray(b, g_dtype),
            jnp.asarray(beta, dtype),
            1,
        )
        extra += nc if refresh is not None else 0
        a = float(np.asarray(acc)[1:].mean())
        G = np.asarray(gs).T  # (chains, L): chain c's states in order
        thresholds.append(float(b))
        betas.append(beta)
        accs.append(a)
        levels.append(G)
        z = jnp.swapaxes(zs, 0, 1).reshape(nc * L, dim)
        g = G.reshape(-1)
        if progress is not None:
            progress(j, float(b), beta, a)
        beta = float(beta_end)
    sims = o.n + (len(levels) - 1) * (o.n - nc) + extra
    return SubsetRun(
        options=o,
        g=tuple(levels),
        thresholds=tuple(thresholds),
        betas=tuple(betas),
        acceptance=tuple(accs),
        simulations=sims,
        seed_evaluations=nc if refresh is not None else 0,
    )


def replicate_estimate(estimates: list[TailEstimate], conf: float) -> TailEstimate:
    """Combine ``K >= 2`` independent runs' estimates of one threshold: ``p_hat`` their mean,
    ``cov = sd / (p_hat sqrt(K))`` from their spread (every correlation included, none
    modelled), the interval ``p_hat +- t_{K-1} sd / sqrt(K)`` (t quantile at ``(1 + conf)/2``,
    clipped to [0, 1]); ``cov_bound``: the runs' Au–Beck bounds combined as for a mean
    (``sqrt(sum (p_k cov_bound_k)^2) / (K p_hat)``); levels: the most any run used;
    simulations: all runs'."""
    k = len(estimates)
    if k < 2:
        raise ValueError(f"replicates: got {k}; allowed is >= 2")
    p = np.asarray([e.p_hat for e in estimates])
    mean = float(p.mean())
    sd = float(p.std(ddof=1))
    half = float(sps.t.ppf(0.5 + conf / 2, k - 1)) * sd / math.sqrt(k)
    finite = [e.p_hat * e.cov_bound for e in estimates if math.isfinite(e.cov_bound)]
    bound = math.sqrt(sum(x * x for x in finite)) / (k * mean) if mean > 0 and finite else math.inf
    return TailEstimate(
        threshold=estimates[0].threshold,
        p_hat=mean,
        cov=sd / (mean * math.sqrt(k)) if mean > 0 else math.inf,
        cov_bound=bound,
        ci_low=max(mean - half, 0.0),
        ci_high=min(mean + half, 1.0) if mean > 0 else max(e.ci_high for e in estimates),
        levels=max(e.levels for e in estimates),
        simulations=sum(e.simulations for e in estimates),
    )
