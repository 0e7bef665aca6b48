"""Measurement noise and input disturbance models (MODEL.md §1 eq. 7, §7).

Noise ``nu`` is uniform in ``[-a_i, a_i]`` on each of the six state components,
redrawn every control sample from ``fold_in(key, sample_index)``.

A :class:`Disturbance` is one vehicle's *realisation* of the input disturbance
``delta = (dx, dy, dtheta)``; every model keeps ``|delta_i| <= level_i`` (the
``||delta||_inf <= delta_bar`` of Theorem 6):

- ``none``: zero.
- ``constant`` (default, MODEL.md §7): planar part of norm exactly the planar level in
  a uniformly random direction, yaw part uniform in ``[-level, level]``.
- ``piecewise``: a fresh ``constant`` draw every ``hold`` seconds (``hold`` should
  be a multiple of Ts: the value is taken at each control sample and held).
- ``sinusoid``: ``level_i sin(2 pi f_i t + phi_i)`` with ``f_i`` uniform in
  ``[f_min, f_max]`` Hz and ``phi_i`` uniform in ``[0, 2 pi)``.
- ``parametric``: explicit parameters, not drawn (the worst-case search of
  :mod:`hovercraft_jax.analyses.worstcase`): per component ``i`` the raw signal
  ``r_i(t) = pieces_i[j(t)] + value_i + sum_m amp_im sin(2 pi freq_im t + phase_im)``
  (``j(t) = floor(t_sample / hold)``, clipped to the last piece: K pieces of ``hold``
  seconds, held over each control period), then ``delta_i = level_i clip(r_i, -1, 1)``;
  with ``bound = "disk"`` the planar part is further scaled into the disk
  ``||(dx/level_x, dy/level_y)|| <= 1 - 8 eps`` (eps: the precision's; the set the ``constant`` model draws from the
  edge of).  So ``|delta_i(t)| <= level_i`` at every t, whatever the parameters.
- ``held``: explicit per-sample values (not drawn; the receding-horizon adversary of
  :mod:`hovercraft_jax.analyses.worstcase` and its replay): ``samples`` (n, 3), the value
  of control period ``k`` is ``samples[k]`` (clipped to the last row), held over the
  period.  It is indexed by the sample index, not by ``t_sample / Ts`` (which, rounded in
  float32, picks the neighbouring row at some samples).  Nothing clips it: an admissible
  realisation is one whose rows satisfy the bound (checked where it is built).

Any model's signal may be shifted by a pinned ``offset`` (3,) (a study's
``disturbance.vector``: e.g. the constant disturbance a calibration fitted), the same for
every vehicle: then ``|delta_i - offset_i| <= level_i``.  How a vehicle's realisation is
drawn (level, model, its options and the offset) is one :class:`DisturbanceSettings`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import jax
import jax.numpy as jnp

from . import threefry, trig

__all__ = [
    "DISTURBANCE_MODELS",
    "Disturbance",
    "DisturbanceSettings",
    "disturbance_settings",
    "unit_noise",
    "uniform_from_unit",
    "noise_sequence",
    "draw_noise",
    "draw_constant",
    "constant_from_uniforms",
    "DISTURBANCE_UNIFORMS",
    "DISTURBANCE_PATHS",
    "PIECE_PATH",
    "CONSTANT_PATHS",
    "disturbance_uniforms",
    "disturbance_uniforms_from_words",
    "disturbance_from_uniforms",
    "draw_disturbance",
    "disturbance_fn",
    "parametric_disturbance",
    "held_disturbance",
]

DISTURBANCE_MODELS = ("none", "constant", "piecewise", "sinusoid")
#: the disk's radius below 1, in units of the precision's epsilon, of the ``parametric`` model's
#: planar part and of the adversary's planar pushes: so that ``||delta_xy|| <= level`` holds once
#: rounded in float32 as in float64
DISK_ULPS = 8
#: models with explicit parameters (built by :func:`parametric_disturbance` and
#: :func:`held_disturbance`, not drawn)
PARAMETRIC_MODELS = ("parametric", "held")


def uniform_from_unit(f: Any, lo: Any, hi: Any, dtype: Any) -> jax.Array:
    """A uniform in ``[lo, hi)`` from a uniform ``f`` in ``[0, 1)``, with exactly the arithmetic
    of ``jax.random.uniform(key, shape, dtype, lo, hi)`` (so ``f = uniform(key, shape, dtype)``
    gives that draw bit for bit)."""
    lo = jnp.asarray(lo, dtype)
    hi = jnp.asarray(hi, dtype)
    return jnp.maximum(lo, jnp.asarray(f, dtype) * (hi - lo) + lo)


def unit_noise(key: jax.Array, dtype: Any) -> jax.Array:
    """One sample of *unit* measurement noise, uniform in ``[-1, 1]`` per component, shape (6,)
    (the noise is ``nu = amplitude * unit``): ``jax.random.uniform(key, (6,), dtype, -1, 1)``
    bit for bit, through the unrolled hash of :mod:`~hovercraft_jax.core.threefry`."""
    return threefry.uniform(key, 6, dtype, -1.0, 1.0)


def sample_noise_words(k1: Any, k2: Any, k: Any, dtype: Any) -> jax.Array:
    """The unit noise of sample ``k`` for noise keys given by their two uint32 words ``(k1, k2)``
    (any shape ``S``), component first: shape ``(6,) + S``; for one key it is
    ``unit_noise(fold_in(key, k))``, bit for bit.  (The Monte Carlo engine draws a whole batch
    this way, one contiguous vector per component.)"""
    return threefry.uniform_words(*threefry.fold_in_words(k1, k2, k), 6, dtype, -1.0, 1.0)


def noise_sequence(key: jax.Array, n_samples: int, dtype: Any) -> jax.Array:
    """The unit noise a vehicle's noise key draws at samples ``0 .. n_samples - 1``, shape
    (n_samples, 6): what :func:`hovercraft_jax.core.simulate.step` draws from ``fold_in(key, k)``."""
    return jax.vmap(lambda k: unit_noise(threefry.fold_in(key, k), dtype))(jnp.arange(n_samples))


def draw_noise(key: jax.Array, amplitude: Any, dtype: Any) -> jax.Array:
    """One sample of measurement noise, uniform in ``[-a, a]`` per component, shape (6,)."""
    return jnp.asarray(amplitude, dtype) * unit_noise(key, dtype)


def constant_from_uniforms(f_angle: Any, f_yaw: Any, level: Any, dtype: Any) -> jax.Array:
    """MODEL.md §7 constant value from two uniforms in ``[0, 1)``: ``(dx, dy)`` of norm
    ``level[0]`` (``level[1]`` scales y) at the angle ``2 pi f_angle``, ``dtheta = level[2] (2 f_yaw - 1)``."""
    level = jnp.asarray(level, dtype)
    ang = uniform_from_unit(f_angle, 0.0, 2 * jnp.pi, dtype)
    yaw = uniform_from_unit(f_yaw, -1.0, 1.0, dtype)
    return jnp.stack([level[0] * jnp.cos(ang), level[1] * jnp.sin(ang), level[2] * yaw])


def draw_constant(key: jax.Array, level: Any, dtype: Any) -> jax.Array:
    """MODEL.md §7 constant draw: ``(dx, dy)`` of norm ``level[0]`` (planar level; the
    ``level[1]`` entry scales y, equal to ``level[0]`` by default) in a random
    direction, ``dtheta`` uniform in ``[-level[2], level[2]]``."""
    f = threefry.words_to_uniform(*threefry.derive_words(*threefry.key_words(key), CONSTANT_PATHS), dtype)
    return constant_from_uniforms(f[0], f[1], level, dtype)


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Disturbance:
    """One realisation of the disturbance (see module docstring).

    level (3,) [m/s^2, m/s^2, rad/s^2]; value (3,) constant value; freq (3,) [Hz];
    phase (3,) [rad]; key: key data for ``piecewise``; hold [s].  ``parametric``
    only: value (3,) the raw constant, freq/phase/amp (3, M) the sinusoids, pieces
    (3, K) the raw piecewise values, hold the piece length [s], bound ``"box"`` or
    ``"disk"`` (static).  ``held`` only: samples (n, 3) the value of each control period
    [m/s^2, m/s^2, rad/s^2].  offset (3,) [m/s^2, m/s^2, rad/s^2]: a pinned value added to the
    model's signal (None: none).
    """

    level: Any
    value: Any
    freq: Any
    phase: Any
    key: Any
    hold: Any = 2.0
    model: str = field(default="constant", metadata={"static": True})
    amp: Any = None
    pieces: Any = None
    bound: str = field(default="box", metadata={"static": True})
    offset: Any = None
    samples: Any = None


#: the counter paths (:func:`~hovercraft_jax.core.threefry.derive_words`) of the disturbance
#: uniforms under a disturbance key: ``k_const, k_freq, k_phase, k_piece = split(key, 4)``,
#: ``ka, kb = split(k_const)``; (constant angle, constant yaw) = ``uniform(ka, ())``,
#: ``uniform(kb, ())``, then ``uniform(k_freq, (3,))`` and ``uniform(k_phase, (3,))``
DISTURBANCE_PATHS = ((0, 0, 0), (0, 1, 0), (1, 0), (1, 1), (1, 2), (2, 0), (2, 1), (2, 2))
#: the path of the key of the ``piecewise`` pieces (``k_piece``)
PIECE_PATH = (3,)
#: the paths of the two uniforms of :func:`draw_constant`: ``uniform(ka, ())``, ``uniform(kb, ())``
#: for ``ka, kb = split(key)``
CONSTANT_PATHS = ((0, 0), (1, 0))
#: how many uniforms in [0, 1) one drawn disturbance takes (:func:`disturbance_uniforms`)
DISTURBANCE_UNIFORMS = len(DISTURBANCE_PATHS)


def disturbance_uniforms(key: jax.Array, dtype: Any) -> tuple[jax.Array, jax.Array]:
    """The uniforms in ``[0, 1)`` a disturbance key draws, (8,) = (constant angle, constant
    yaw, 3 frequencies, 3 phases), and the key data of the ``piecewise`` pieces: the draws of
    :data:`DISTURBANCE_PATHS` (``jax.random``'s bits, one hash per depth of the key tree)."""
    words = threefry.derive_words(*threefry.key_words(key), DISTURBANCE_PATHS + (PIECE_PATH,))
    return disturbance_uniforms_from_words(*words, dtype)


def disturbance_uniforms_from_words(y1: Any, y2: Any, dtype: Any) -> tuple[jax.Array, jax.Array]:
    """:func:`disturbance_uniforms` from the hash words of :data:`DISTURBANCE_PATHS` followed by
    :data:`PIECE_PATH` (leading axis; a caller that derives them within a larger key tree)."""
    n = DISTURBANCE_UNIFORMS
    return threefry.words_to_uniform(y1[:n], y2[:n], dtype), jnp.stack([y1[n], y2[n]], axis=-1)


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class DisturbanceSettings:
    """How a vehicle's disturbance is drawn (module docstring): what :func:`draw_disturbance`
    and :func:`disturbance_from_uniforms` take besides the key or the uniforms.

    level: the bound(s) ``|delta_i| <= level_i``, scalar or (3,) [m/s^2, m/s^2, rad/s^2];
    model: one of :data:`DISTURBANCE_MODELS` (static: it picks the signal's code); hold: the
    ``piecewise`` piece length [s]; f_min, f_max: the ``sinusoid`` frequency range [Hz];
    offset: a pinned (3,) [m/s^2, m/s^2, rad/s^2] added to the model's signal (None: none).
    A model outside :data:`DISTURBANCE_MODELS` raises ``ValueError`` here, before any draw.

    ```pycon
    >>> settings = DisturbanceSettings(level=0.1, model="sinusoid", f_min=0.2, f_max=0.9)
    >>> settings.model, settings.hold, settings.offset
    ('sinusoid', 2.0, None)
    >>> DisturbanceSettings(level=0.1, model="sine")
    Traceback (most recent call last):
    ...
    ValueError: disturbance.model: got 'sine'; allowed: none, constant, piecewise, sinusoid

    ```
    """

    level: Any = 0.0
    model: str = field(default="constant", metadata={"static": True})
    hold: Any = 2.0
    f_min: Any = 0.05
    f_max: Any = 0.5
    offset: Any = None

    def __post_init__(self) -> None:
        if self.model not in DISTURBANCE_MODELS:
            raise ValueError(f"disturbance.model: got {self.model!r}; allowed: {', '.join(DISTURBANCE_MODELS)}")


def disturbance_settings(disturbance: Any, **options: Any) -> DisturbanceSettings:
    """``disturbance`` as a :class:`DisturbanceSettings`: settings as they are; a plain level
    (scalar or (3,)) with ``options``, the settings' other fields (none given: the ``constant``
    model; the older keyword form of :func:`draw_disturbance` and :func:`disturbance_from_uniforms`).
    An option that is no field, or options beside settings (they belong in them), raise ``TypeError``."""
    allowed = [f.name for f in dataclasses.fields(DisturbanceSettings) if f.name != "level"]
    unknown = [k for k in options if k not in allowed]
    if unknown:
        raise TypeError(f"unexpected keyword argument {unknown[0]!r}: allowed are {', '.join(allowed)}")
    if not isinstance(disturbance, DisturbanceSettings):
        return DisturbanceSettings(level=disturbance, **options)
    if options:
        given = ", ".join(f"{k}=..." for k in options)
        raise TypeError(f"DisturbanceSettings(...) and {given} beside it: allowed is DisturbanceSettings(..., {given})")
    return disturbance


def disturbance_from_uniforms(
    f: Any, piece_key: Any, disturbance: Any, *, dtype: Any = None, **options: Any
) -> Disturbance:
    """One vehicle's disturbance from its uniforms ``f`` (8,) in ``[0, 1)`` and the key data
    ``piece_key`` of the ``piecewise`` pieces (see :func:`disturbance_uniforms`), as
    ``disturbance`` says (a :class:`DisturbanceSettings`, or a plain level: the ``constant`` model;
    the older form, a level with the other settings as keywords, :func:`disturbance_settings`, gives
    the same realisation), shifted by the settings' ``offset`` (3,) when given."""
    settings = disturbance_settings(disturbance, **options)
    dtype = dtype or jnp.result_type(float)
    f = jnp.asarray(f, dtype)
    level = jnp.broadcast_to(jnp.asarray(settings.level, dtype), (3,))
    value = constant_from_uniforms(f[0], f[1], level, dtype)
    f_min, f_max = settings.f_min, settings.f_max
    freq = uniform_from_unit(f[2:5], 0.0, 1.0, dtype) * (jnp.asarray(f_max, dtype) - f_min) + jnp.asarray(f_min, dtype)
    phase = uniform_from_unit(f[5:8], 0.0, 2 * jnp.pi, dtype)
    return Disturbance(
        level=level,
        value=value,
        freq=freq,
        phase=phase,
        key=piece_key,
        hold=jnp.asarray(settings.hold, dtype),
        model=settings.model,
        offset=None if settings.offset is None else jnp.asarray(settings.offset, dtype),
    )


def draw_disturbance(key: jax.Array, disturbance: Any, *, dtype: Any = None, **options: Any) -> Disturbance:
    """Draw one vehicle's disturbance realisation from ``key`` as ``disturbance`` says (a
    :class:`DisturbanceSettings`, or a plain level: the ``constant`` model; the older keyword form
    as in :func:`disturbance_from_uniforms`), shifted by the settings' ``offset``.

    ```pycon
    >>> import jax
    >>> settings = DisturbanceSettings(level=0.1, model="sinusoid", f_min=0.2, f_max=0.9)
    >>> d = draw_disturbance(jax.random.key(0), settings)
    >>> d.model, d.level.shape, bool(jnp.all((d.freq >= 0.2) & (d.freq <= 0.9)))
    ('sinusoid', (3,), True)
    >>> c = draw_disturbance(jax.random.key(0), 0.1)  # a plain level: the constant model
    >>> c.model, round(float(jnp.hypot(c.value[0], c.value[1])), 6)  # planar norm: the level
    ('constant', 0.1)

    ```
    """
    settings = disturbance_settings(disturbance, **options)
    dtype = dtype or jnp.result_type(float)
    f, piece_key = disturbance_uniforms(key, dtype)
    return disturbance_from_uniforms(f, piece_key, settings, dtype=dtype)


def disturbance_fn(d: Disturbance, t_sample: Any, k: Any = None) -> Callable[[Any], jax.Array]:
    """The disturbance over the control period ``k`` that starts at ``t_sample`` [s], as a
    function of time (evaluated at the RK4 stages): the model's signal plus ``d.offset``.
    The sample index ``k`` is read by the ``held`` model only (it must be given there);
    every other model is a function of time alone."""
    fn = _model_fn(d, t_sample, k)
    if d.offset is None:
        return fn
    offset = d.offset
    return lambda t: fn(t) + offset


def _model_fn(d: Disturbance, t_sample: Any, k: Any) -> Callable[[Any], jax.Array]:
    if d.model == "held":
        if k is None:
            raise ValueError("disturbance_fn: the held model needs the sample index k")
        row = jnp.clip(jnp.asarray(k, jnp.int32), 0, d.samples.shape[-2] - 1)
        value = d.samples[row]
        return lambda t: value
    if d.model == "none":
        zero = jnp.zeros_like(d.value)
        return lambda t: zero
    if d.model == "constant":
        return lambda t: d.value
    if d.model == "piecewise":
        piece = jnp.floor(t_sample / d.hold + 1e-6).astype(jnp.int32)
        key = threefry.fold_in(jax.random.wrap_key_data(d.key), piece)
        value = draw_constant(key, d.level, d.value.dtype)
        return lambda t: value
    if d.model == "parametric":
        return _parametric_fn(d, t_sample)
    # sinusoid
    two_pi = jnp.asarray(2 * jnp.pi, d.value.dtype)
    return lambda t: d.level * trig.sin(two_pi * d.freq * t + d.phase)


def parametric_disturbance(
    level: Any,
    *,
    pieces: Any,
    value: Any,
    amp: Any,
    freq: Any,
    phase: Any,
    hold: Any,
    bound: str = "box",
    dtype: Any = None,
) -> Disturbance:
    """A ``parametric`` disturbance (module docstring): level (3,); pieces (3, K);
    value (3,); amp, freq [Hz], phase [rad] (3, M); hold: piece length [s];
    bound ``"box"`` (per component) or ``"disk"`` (planar norm)."""
    if bound not in ("box", "disk"):
        raise ValueError(f"bound: got {bound!r}; allowed: box, disk")
    dtype = dtype or jnp.result_type(float)
    level = jnp.asarray(level, dtype)
    if level.ndim == 0:
        level = jnp.full((3,), level)
    return Disturbance(
        level=level,
        value=jnp.asarray(value, dtype),
        freq=jnp.asarray(freq, dtype),
        phase=jnp.asarray(phase, dtype),
        key=jnp.zeros(jnp.shape(value)[:-1] + (2,), jnp.uint32),
        hold=jnp.asarray(hold, dtype),
        model="parametric",
        amp=jnp.asarray(amp, dtype),
        pieces=jnp.asarray(pieces, dtype),
        bound=bound,
    )


def _parametric_fn(d: Disturbance, t_sample: Any) -> Callable[[Any], jax.Array]:
    dtype = d.value.dtype
    n_pieces = d.pieces.shape[-1]
    j = jnp.clip(jnp.floor(t_sample / d.hold + 1e-6).astype(jnp.int32), 0, n_pieces - 1)
    base = d.pieces[:, j] + d.value  # held over the control period
    two_pi = jnp.asarray(2 * jnp.pi, dtype)

    def fn(t: Any) -> jax.Array:
        raw = base + jnp.sum(d.amp * trig.sin(two_pi * d.freq * t + d.phase), axis=-1)
        u = jnp.clip(raw, -1.0, 1.0)
        if d.bound == "disk":
            # into the disk of radius 1 - 8 ulp: the norm of level * u, rounded in the run's
            # precision, then stays within the level (1 / max(r, 1) left it an ulp outside)
            r = jnp.sqrt(u[0] ** 2 + u[1] ** 2)
            edge = jnp.asarray(1.0 - DISK_ULPS * jnp.finfo(dtype).eps, dtype)
            scale = jnp.where(r > edge, edge / jnp.where(r > edge, r, 1.0), 1.0)
            u = jnp.stack([u[0] * scale, u[1] * scale, u[2]])
        return d.level * u

    return fn


def held_disturbance(level: Any, samples: Any, *, offset: Any = None, dtype: Any = None) -> Disturbance:
    """A ``held`` disturbance (module docstring): ``samples`` (n, 3) the value of each control
    period [m/s^2, m/s^2, rad/s^2] (about the pinned ``offset`` (3,), when given); ``level`` (3,)
    (or a scalar) the bound it was built under (kept for the record: the model does not clip).
    Leading axes of ``samples`` (..., n, 3) make a batch of them (one level per member)."""
    dtype = dtype or jnp.result_type(float)
    samples = jnp.asarray(samples, dtype)
    if samples.ndim < 2 or samples.shape[-1] != 3:
        raise ValueError(f"held_disturbance: samples has shape {samples.shape}: allowed is (samples, 3)")
    level = jnp.broadcast_to(jnp.asarray(level, dtype), samples.shape[:-2] + (3,))  # (3,) per member
    zero = jnp.zeros(samples.shape[:-2] + (3,), dtype)
    return Disturbance(
        level=level,
        value=zero,
        freq=zero,
        phase=zero,
        key=jnp.zeros(samples.shape[:-2] + (2,), jnp.uint32),
        hold=jnp.zeros(samples.shape[:-2], dtype),
        model="held",
        offset=None if offset is None else jnp.asarray(offset, dtype),
        samples=samples,
    )
