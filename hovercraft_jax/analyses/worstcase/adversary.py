"""The receding-horizon adversary: at every control sample it plays the admissible noise and
disturbance whose look-ahead rollout of the true loop ends in the largest error.

At sample ``k``, from the true state and controller memory:

1. *noise candidates* (unit noise ``u``, ``nu = amplitude u``): the 64 corners of ``[-1, 1]^6``,
   zero, and ``interior`` draws uniform in the box.  Each is put through one true step; what
   a noise can change is the sampled decision, the pair of hysteresis signs (at most four; the
   paper law's fan command is a function of it), so the candidates reduce to the reachable
   sign pairs, each represented by one candidate (among those that reach it, the one of highest
   random priority: the seed's tie-breaking);
2. *disturbance candidates* from the admissible set (``|delta_i - offset_i| <= level_i``, the
   planar part in the disk or the box): the planar push along the current position error
   (outward, at full norm), ``directions`` evenly spaced planar directions at full norm (the set
   rotated by a random phase at each sample), each with the yaw part at ``+level`` and
   ``-level``;
3. each (sign pair, disturbance) is scored by a rollout of the true loop over ``horizon``
   samples: the candidate noise at sample ``k``, then the continuation policy
   (``"nominal"``: the noise-free law; ``"held"``: the candidate's noise kept), the disturbance
   held at the candidate throughout; the score is the largest ``||e||`` over the look-ahead's
   samples inside the run;
4. the best candidate (ties: the highest priority) is recorded as ``u_k`` and ``delta_k`` and the
   true state advances by exactly :func:`~hovercraft_jax.core.simulate.step` with them.

The realisation (unit noise (samples, 6), held disturbance (samples, 3) about the pinned
offset) is an input of the ordinary closed loop (the ``held`` disturbance model), so
:func:`~.replay.replay` re-simulates it; the sample loop is compiled one block (one simulated
second) per call.  The budget of a run in simulations: every simulated sample of every
candidate, divided by the run's samples (:meth:`AdversarySettings.simulations`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from ...core.disturbances import DISK_ULPS, Disturbance, held_disturbance
from ...core.simulate import SimState, broadcast_tree, initial_state, scenario_axes, step
from .problem import Problem, _scenario

__all__ = [
    "CONTINUATIONS",
    "AdversarySettings",
    "AdversaryRun",
    "noise_candidates",
    "disturbance_units",
    "adversary",
    "admissibility_errors",
    "adversary_block",
]

#: the continuation policies of the look-ahead (module docstring)
CONTINUATIONS = ("nominal", "held")
#: the reachable decisions: (sign u1, sign u2) pairs, index 2 (u1 > 0) + (u2 > 0)
_PAIRS = 4


@dataclass(frozen=True)
class AdversarySettings:
    """The adversary's candidate sets and look-ahead (module docstring): ``horizon`` samples of
    look-ahead; ``interior`` random interior noise candidates per sample (besides the 65 fixed
    ones); ``directions`` planar disturbance directions (rotated at random at each sample);
    ``continuation`` the policy after the candidate's sample (:data:`CONTINUATIONS`); ``block``
    samples per compiled call (0: one simulated second)."""

    horizon: int = 25
    interior: int = 15
    directions: int = 8
    continuation: str = "nominal"
    block: int = 0

    @property
    def noise_candidates(self) -> int:
        """Noise candidates per sample (corners, zero, interior)."""
        return 65 + int(self.interior)

    @property
    def disturbance_candidates(self) -> int:
        """Disturbance candidates per sample (outward and evenly spaced directions, yaw +-level)."""
        return 2 * (1 + int(self.directions))

    def simulations(self, n_samples: int) -> float:
        """The budget of one run over ``n_samples`` samples, in run-length simulations: per
        sample one step of each noise candidate, ``horizon`` steps of each scored candidate
        and the advance."""
        per_sample = self.noise_candidates + _PAIRS * self.disturbance_candidates * int(self.horizon) + 1
        return float(per_sample)  # n_samples x per_sample steps / n_samples steps per simulation

    def sims_at(self, k: Any, n_samples: int) -> Any:
        """The budget spent [simulations] once samples ``0 .. k`` of a run of ``n_samples`` samples
        are decided: ``(k + 1) / n_samples`` of :meth:`simulations` (``k`` may be an array)."""
        return (np.asarray(k, float) + 1.0) / n_samples * self.simulations(n_samples)


def noise_candidates(key: jax.Array, interior: int, dtype: Any) -> jax.Array:
    """The unit noise candidates of one sample (65 + interior, 6): the corners of ``[-1, 1]^6``
    (component ``c`` of corner ``j`` is ``+1`` where bit ``c`` of ``j`` is set), zero, then
    ``interior`` uniform draws from ``key``."""
    bits = (jnp.arange(64)[:, None] >> jnp.arange(6)[None, :]) & 1
    corners = jnp.where(bits == 1, 1.0, -1.0).astype(dtype)
    inner = jax.random.uniform(key, (int(interior), 6), dtype, -1.0, 1.0)
    return jnp.concatenate([corners, jnp.zeros((1, 6), dtype), inner])


def disturbance_units(error: jax.Array, directions: int, bound: str, dtype: Any, phase: Any = 0.0) -> jax.Array:
    """The disturbance candidates of one sample as fractions of the level (2 (1 + directions), 3):
    the planar push along ``error`` (2,) [m] (the x axis where it is zero) and ``directions``
    directions at angles ``2 pi (j + phase) / directions`` (``phase`` in [0, 1): the seed's
    rotation of the set at this sample), each at full norm (``"disk"``: on the
    unit circle, scaled by 1 - 8 ulp; ``"box"``: out to the box's edge), with yaw ``+1`` then
    ``-1``."""
    norm = jnp.sqrt(jnp.sum(error**2))
    out = jnp.where(norm > 0, error / jnp.where(norm > 0, norm, 1.0), jnp.asarray([1.0, 0.0], dtype))
    ang = 2 * jnp.pi * (jnp.arange(int(directions), dtype=dtype) + jnp.asarray(phase, dtype)) / max(int(directions), 1)
    planar = jnp.concatenate([out[None], jnp.stack([jnp.cos(ang), jnp.sin(ang)], axis=-1)]).astype(dtype)
    if bound == "box":
        planar = planar / jnp.max(jnp.abs(planar), axis=-1, keepdims=True)
    else:
        planar = planar * jnp.asarray(1.0 - DISK_ULPS * float(jnp.finfo(dtype).eps), dtype)
    n = planar.shape[0]
    yaw = jnp.concatenate([jnp.ones((n, 1), dtype), -jnp.ones((n, 1), dtype)])
    return jnp.concatenate([jnp.tile(planar, (2, 1)), yaw], axis=-1)


def _constant(pb: Problem, values: jax.Array) -> Disturbance:
    """Constant disturbances of the given values (C, 3) [m/s^2, m/s^2, rad/s^2] (about the pinned
    offset, which :func:`~.problem._scenario` adds): the candidates' held disturbance."""
    n = values.shape[0]
    z = jnp.zeros_like(values)
    return Disturbance(
        level=jnp.broadcast_to(pb.level, (n, 3)),
        value=values,
        freq=z,
        phase=z,
        key=jnp.zeros((n, 2), jnp.uint32),
        hold=jnp.zeros((n,), values.dtype),
        model="constant",
    )


def _batched_step(key: jax.Array, states: SimState, k: Any, sc: Any, noise: jax.Array) -> tuple[SimState, Any]:
    """One step of a batch (the vmap of the replay's :func:`~hovercraft_jax.core.simulate.rollout`)."""
    keys = jnp.broadcast_to(key, (noise.shape[0],) + key.shape)
    return jax.vmap(step, in_axes=(0, 0, None, scenario_axes(), 0))(keys, states, k, sc, noise)


def _error(pb: Problem, X: jax.Array, t: Any) -> jax.Array:
    """||e|| [m] of states X (..., 6) at time ``t`` [s] against the reference position."""
    p = jnp.asarray(pb.cell.reference(t), X.dtype)
    return jnp.sqrt(jnp.sum((X[..., :2] - jnp.broadcast_to(p, X[..., :2].shape)) ** 2, axis=-1))


def _choose(
    pb: Problem, state: SimState, k: Any, key: jax.Array, st: AdversarySettings, bound: str, n_samples: int
) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Sample ``k``'s choice from ``state``: (unit noise (6,), disturbance about the offset (3,),
    the chosen candidate's score [m])."""
    dtype = state.X.dtype
    nkey = jax.random.wrap_key_data(pb.noise_key)
    k_int, k_pri, k_dir = jax.random.split(jax.random.fold_in(key, k), 3)
    cands = noise_candidates(k_int, st.interior, dtype)
    nc = cands.shape[0]
    one = lambda n: broadcast_tree(state, n)  # noqa: E731
    zero_dist = _constant(pb, jnp.zeros((nc, 3), dtype))
    _, out = _batched_step(nkey, one(nc), k, _scenario(pb, zero_dist, nc), cands)
    pair = 2 * (out.sign_u1 > 0).astype(jnp.int32) + (out.sign_u2 > 0).astype(jnp.int32)
    priority = jax.random.uniform(k_pri, (nc,), dtype)
    hit = pair[None, :] == jnp.arange(_PAIRS, dtype=jnp.int32)[:, None]  # (4, nc)
    rep = jnp.argmax(jnp.where(hit, priority[None, :], -1.0), axis=1)
    reachable = jnp.any(hit, axis=1)
    rep_pri = jnp.where(reachable, priority[rep], -1.0)
    e_now = state.X[:2] - jnp.asarray(pb.cell.reference(jnp.asarray(k, dtype) * pb.cell.run.Ts), dtype)
    units = disturbance_units(e_now, st.directions, bound, dtype, jax.random.uniform(k_dir, (), dtype))
    nd = units.shape[0]
    values = jnp.asarray(pb.level, dtype)[None, :] * units  # (nd, 3)
    # the scored candidates: every reachable pair with every disturbance (pair-major)
    u_c = jnp.repeat(cands[rep], nd, axis=0)
    d_c = jnp.tile(values, (_PAIRS, 1))
    c = u_c.shape[0]
    sc = _scenario(pb, _constant(pb, d_c), c)
    cont = jnp.zeros_like(u_c) if st.continuation == "nominal" else u_c
    Ts = jnp.asarray(pb.cell.run.Ts, dtype)

    def body(carry: tuple[SimState, jax.Array], j: jax.Array) -> tuple[tuple[SimState, jax.Array], None]:
        s, best = carry
        new, _ = _batched_step(nkey, s, k + j, sc, jnp.where(j == 0, u_c, cont))
        e = _error(pb, new.X, (jnp.asarray(k + j + 1, dtype)) * Ts)
        inside = k + j + 1 <= n_samples - 1
        return (new, jnp.where(inside, jnp.maximum(best, e), best)), None

    (_, score), _ = jax.lax.scan(body, (one(c), jnp.zeros((c,), dtype)), jnp.arange(int(st.horizon)))
    score = jnp.where(jnp.repeat(reachable, nd), score, -jnp.inf)
    best = jnp.max(score)
    tie = jnp.where(score == best, jnp.repeat(rep_pri, nd), -2.0)
    j = jnp.argmax(tie)
    return u_c[j], d_c[j], best


@partial(jax.jit, static_argnames=("st", "bound", "n_samples"))
def adversary_block(
    pb: Problem, state: SimState, ks: jax.Array, key: jax.Array, st: AdversarySettings, bound: str, n_samples: int
) -> tuple[SimState, tuple[jax.Array, ...]]:
    """Samples ``ks`` (B,) of the adversary from ``state``: the new state and per sample the unit
    noise (B, 6), the disturbance about the offset (B, 3), the state X (B, 6) and the reference
    position (B, 2) at t_k (as the replay records them) and the chosen score (B,) [m]."""
    nkey = jax.random.wrap_key_data(pb.noise_key)

    def body(s: SimState, k: jax.Array) -> tuple[SimState, tuple[jax.Array, ...]]:
        u, d, score = _choose(pb, s, k, key, st, bound, n_samples)
        # the advance: exactly the replay's step (a batch of two, as simulate_batch runs one vehicle)
        held = jax.tree.map(lambda a: jnp.stack([a, a]), held_disturbance(pb.level, d[None], dtype=d.dtype))
        new, out = _batched_step(nkey, broadcast_tree(s, 2), k, _scenario(pb, held, 2), jnp.stack([u, u]))
        new = jax.tree.map(lambda a: a[0], new)
        return new, (u, d, out.X[0], out.p_ref[0], score)

    return jax.lax.scan(body, state, ks)


@dataclass(frozen=True)
class AdversaryRun:
    """One adversary run: ``noise_unit`` (samples, 6) and ``held`` (samples, 3) [m/s^2, m/s^2,
    rad/s^2] the realisation (the disturbance about the cell's pinned offset); ``t`` (samples,)
    [s], ``e`` (samples,) [m] ||e(t_k)|| of the true loop as the search advanced it; ``score``
    (samples,) [m] each sample's chosen look-ahead score; ``worst`` [m] the window max of ``e``
    (the search's internal value); ``sims`` its budget [simulations]; ``wall_s`` [s];
    ``block_end`` the samples decided at the end of each compiled block and ``block_wall_s`` [s]
    the wall time then."""

    noise_unit: np.ndarray
    held: np.ndarray
    t: np.ndarray
    e: np.ndarray
    score: np.ndarray
    worst: float
    sims: float
    wall_s: float
    block_end: np.ndarray
    block_wall_s: np.ndarray


def adversary(
    pb: Problem,
    st: AdversarySettings,
    *,
    seed: int,
    bound: str = "disk",
    progress: Callable[[float, float, float], None] | None = None,
) -> AdversaryRun:
    """The adversary's run on problem ``pb`` (module docstring) with settings ``st``; ``seed``
    draws the interior candidates, the directions' rotation and the tie-breaking priorities (``jax.random.key(seed)``,
    folded with the sample index); ``bound``: the disturbance's admissible set (``"disk"`` or
    ``"box"``).  ``progress(t, duration, worst so far)`` [s, s, m] after every block (one
    simulated second by default).  Needs the paper law (its decisions are the sign pairs)."""
    if pb.cell.run.controller != "paper":
        raise ValueError(f"the rollout adversary: allowed is the paper controller, not {pb.cell.run.controller!r}")
    if st.continuation not in CONTINUATIONS:
        raise ValueError(f"continuation: got {st.continuation!r}; allowed: {', '.join(CONTINUATIONS)}")
    dtype = jnp.result_type(float)
    n = pb.cell.run.n_samples()
    Ts = float(pb.cell.run.Ts)
    block = int(st.block) or max(int(round(1.0 / Ts)), 1)
    key = jax.random.key(int(seed))
    state = initial_state(pb.X0, dtype, pb.cell.run.controller)
    transient = float(pb.cell.transient)
    parts: list[tuple[np.ndarray, ...]] = []
    t0 = time.perf_counter()
    worst = -math.inf
    ends, walls = [], []
    for k0 in range(0, n, block):
        ks = jnp.arange(k0, k0 + block)  # the last block runs past the end; its extra samples are dropped
        state, rec = adversary_block(pb, state, ks, key, st, bound, n)
        got = tuple(np.asarray(a)[: n - k0] for a in rec)
        parts.append(got)
        t = (k0 + np.arange(len(got[0]))) * Ts
        e = np.hypot(got[2][:, 0] - got[3][:, 0], got[2][:, 1] - got[3][:, 1])
        if np.any(t >= transient):
            worst = max(worst, float(e[t >= transient].max()))
        ends.append(min(k0 + block, n))
        walls.append(time.perf_counter() - t0)
        if progress is not None:
            progress(min((k0 + block) * Ts, n * Ts), n * Ts, worst)
    u, d, X, p, score = (np.concatenate([q[i] for q in parts]) for i in range(5))
    t = np.asarray(jnp.arange(n).astype(dtype) * jnp.asarray(Ts, dtype))
    e = np.hypot(X[:, 0] - p[:, 0], X[:, 1] - p[:, 1])
    return AdversaryRun(
        noise_unit=u,
        held=d,
        t=t,
        e=e,
        score=score,
        worst=float(e[t >= transient].max()),
        sims=st.simulations(n),
        wall_s=time.perf_counter() - t0,
        block_end=np.asarray(ends, int),
        block_wall_s=np.asarray(walls, float),
    )


def admissibility_errors(noise_unit: Any, held: Any, level: Any, bound: str) -> list[str]:
    """What makes a stored realisation inadmissible, sample by sample in its own precision
    (empty: admissible): ``|u_i| <= 1`` exactly for the unit noise (samples, 6); for the held
    disturbance (samples, 3) about the offset ``|delta_theta| <= level_theta`` and the planar part
    ``||(dx / level_x, dy / level_y)|| <= 1 + 1e-12`` (``"disk"``, evaluated in the stored
    precision and again in float64) or ``|delta_i| <= level_i`` (``"box"``)."""
    u = np.asarray(noise_unit)
    d = np.asarray(held)
    lv = np.asarray(level).astype(d.dtype)
    errs = []
    bad = np.flatnonzero(np.any(np.abs(u) > 1, axis=-1))
    if bad.size:
        errs.append(f"noise: |u_i| > 1 at {bad.size} samples (first {bad[0]})")
    if np.any(np.isnan(u)) or np.any(np.isnan(d)):
        errs.append("a NaN in the realisation")
    bad = np.flatnonzero(np.abs(d[:, 2]) > lv[2])
    if bad.size:
        errs.append(f"disturbance: |delta_theta| > level at {bad.size} samples (first {bad[0]})")
    if bound == "box":
        bad = np.flatnonzero(np.any(np.abs(d[:, :2]) > lv[:2], axis=-1))
    else:
        safe = np.where(lv[:2] > 0, lv[:2], 1)
        r = np.sqrt((d[:, 0] / safe[0]) ** 2 + (d[:, 1] / safe[1]) ** 2)  # in the stored dtype
        d64, l64 = d.astype(np.float64), np.asarray(level, np.float64)
        r64 = np.hypot(d64[:, 0] / np.where(l64[0] > 0, l64[0], 1), d64[:, 1] / np.where(l64[1] > 0, l64[1], 1))
        bad = np.flatnonzero((r > d.dtype.type(1 + 1e-12)) | (r64 > 1 + 1e-12))
    if bad.size:
        errs.append(f"disturbance: the planar part outside the {bound} at {bad.size} samples (first {bad[0]})")
    return errs
