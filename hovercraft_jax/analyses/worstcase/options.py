"""The ``[worstcase]`` table of a study file (with an optional ``[worstcase.quick]``
sub-table): the search options, each with its default and validator."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from functools import partial
from typing import Any

import numpy as np

from ...core.checks import Choice, Interval, Predicate, field_check, param
from ...core.params import POSITIVE
from ...study.reading import layered_options, read_layer
from ...study.schema import BOOL, FigureSettings, StudyError, defaults_of
from .adversary import CONTINUATIONS, AdversarySettings
from .cem import CemSettings
from .methods import METHODS, GradientSettings
from .space import JointSpace, NoiseSpace, SearchSpace, frequency_error

__all__ = [
    "WorstCaseOptions",
    "WORSTCASE_KEYS",
    "SEARCH_CHOICES",
    "default_search",
    "resolve_search",
    "option_error",
    "worstcase_options",
]

_COUNT = Interval(0, low_open=False, integer=True)
#: the rule of a list of cell indices (the one of ``[figures]``'s cell lists)
_CELLS = field_check(FigureSettings, "bands")
_SPACE = defaults_of(SearchSpace)
_NOISE = defaults_of(NoiseSpace)
_GRAD = GradientSettings()
_ADV = AdversarySettings()
#: the single search's methods (seeds = 0)
SINGLE_METHODS = ("cem", "rollout")
_METHODS = Predicate(
    lambda v: isinstance(v, (list, tuple)) and len(v) > 0 and all(m in METHODS for m in v) and len(set(v)) == len(v),
    "a non-empty list of distinct methods from " + ", ".join(repr(m) for m in METHODS),
)
_RATE = Interval(0, low_open=True)
#: the allowed ``search`` lists: what the worst-case search varies
SEARCH_CHOICES = (("disturbance",), ("disturbance", "noise"))
_SEARCH = Predicate(
    lambda v: v is None or (isinstance(v, (list, tuple)) and tuple(v) in SEARCH_CHOICES),
    'the list ["disturbance"] or ["disturbance", "noise"]',
)


def default_search(noise: Any) -> tuple[str, ...]:
    """What is searched where the study does not say (``search`` unset): the noise and the
    disturbance, since Theorem 6's bound holds for every admissible realisation of both, or the
    disturbance alone where the cell has no measurement noise (``noise`` (6,): its amplitudes,
    all 0 with ``noise.level = 0``: nothing to search, and the noise-free search keeps its
    results bit for bit)."""
    return SEARCH_CHOICES[1] if np.any(np.asarray(noise, float) > 0) else SEARCH_CHOICES[0]


def resolve_search(search: tuple[str, ...] | None, noise: Any = None) -> tuple[str, ...]:
    """The search list of a cell with noise amplitudes ``noise`` (6,): ``search`` as given, or
    :func:`default_search` where it is ``None`` (unset; then ``noise`` is needed)."""
    if search is not None:
        return tuple(search)
    if noise is None:
        raise ValueError("worstcase.search is unset: the default depends on the cell's noise amplitudes; pass them")
    return default_search(noise)


def _space(name: str, doc: str) -> Any:
    """A field with the default and validator of ``SearchSpace.name``."""
    return param(_SPACE[name], field_check(SearchSpace, name), doc=doc)


def _noise(name: str, doc: str) -> Any:
    """A field with the default and validator of ``NoiseSpace.name``."""
    return param(_NOISE[name], field_check(NoiseSpace, name), doc=doc)


@dataclass(frozen=True)
class WorstCaseOptions:
    """The search options (the ``[worstcase]`` table; see studies/README.md)."""

    population: int = param(128, Interval(2, low_open=False, integer=True), doc="population per generation")
    generations: int = param(25, Interval(1, low_open=False, integer=True), doc="generations")
    pieces: int = _space("pieces", "piecewise-constant intervals K")
    sinusoids: int = _space("sinusoids", "sinusoids M per component")
    f_min: float = _space("f_min", "lowest sinusoid frequency [Hz]")
    f_max: float = _space("f_max", "highest sinusoid frequency [Hz]")
    bound: str = _space("bound", "'box' (|delta_i| <= level_i) or 'disk' (planar norm)")
    elite_frac: float = param(0.1, Interval(0.0, 1.0, high_open=True), doc="elite fraction")
    sigma0: float = param(1.0, POSITIVE, doc="initial search std")
    search_seed: int = param(0, _COUNT, doc="seed of the search")
    vehicle: int = param(0, _COUNT, doc="the vehicle whose draws are fixed")
    cells: tuple[int, ...] | None = param(None, _CELLS, doc="cell indices (None: all)")
    random_fixed: int = param(1000, _COUNT, doc="random constant draws with the fixed noise")
    seeded: bool = param(True, BOOL, doc="generation 0 = the random constant draws")
    search: tuple[str, ...] | None = param(
        None, _SEARCH, doc="what is searched: disturbance [and noise] (None: both, the disturbance alone without noise)"
    )
    noise_pieces: int = _noise("pieces", "noise: piecewise-constant intervals K")
    noise_sinusoids: int = _noise("sinusoids", "noise: sinusoids M per component")
    noise_f_max: float = _noise("f_max", "noise: highest sinusoid frequency [Hz]")
    seeds: int = param(0, _COUNT, doc="search seeds of the method comparison (0: one CEM search)")
    grad_starts: int = param(_GRAD.starts, Interval(1, low_open=False, integer=True), doc="gradient starts")
    grad_steps: int = param(_GRAD.steps, Interval(1, low_open=False, integer=True), doc="gradient steps")
    grad_lr: float = param(_GRAD.lr, _RATE, doc="Adam step size (units of z)")
    width0: float = param(_GRAD.width0, _RATE, doc="surrogate width at the first step")
    width_min: float = param(_GRAD.width_min, _RATE, doc="surrogate width at the last step")
    temperature: float = param(_GRAD.temperature, _RATE, doc="log-sum-exp temperature [m]")
    refine_sigma0: float = param(_GRAD.refine_sigma0, _RATE, doc="CEM std after the gradient")
    method: str = param("cem", Choice(SINGLE_METHODS), doc="the single search's method (seeds = 0)")
    methods: tuple[str, ...] = param(METHODS, _METHODS, doc="the methods the comparison runs (seeds > 0)")
    rollout_horizon: int = param(
        _ADV.horizon, Interval(1, low_open=False, integer=True), doc="rollout: look-ahead [samples]"
    )
    rollout_interior: int = param(_ADV.interior, _COUNT, doc="rollout: random interior noise candidates per sample")
    rollout_directions: int = param(_ADV.directions, _COUNT, doc="rollout: planar disturbance directions")
    rollout_continuation: str = param(
        _ADV.continuation, Choice(CONTINUATIONS), doc="rollout: the look-ahead's policy after the candidate"
    )

    def space(self, span: float) -> SearchSpace:
        """The search space of these options over ``span`` seconds (the run's duration)."""
        return SearchSpace(
            pieces=int(self.pieces),
            sinusoids=int(self.sinusoids),
            span=float(span),
            f_min=float(self.f_min),
            f_max=float(self.f_max),
            bound=self.bound,
        )

    def joint(self, span: float, noise_amplitude: Any = None) -> JointSpace:
        """The searched space over ``span`` seconds: the disturbance, and the noise where
        ``search`` names it (unset: where ``noise_amplitude`` (6,), the cell's, is not all 0,
        :func:`default_search`)."""
        noise = None
        if "noise" in resolve_search(self.search, noise_amplitude):
            noise = NoiseSpace(
                pieces=int(self.noise_pieces),
                sinusoids=int(self.noise_sinusoids),
                span=float(span),
                f_max=float(self.noise_f_max),
            )
        return JointSpace(self.space(span), noise)

    def cem(self) -> CemSettings:
        """The cross-entropy method's settings, and every method's budget ``population x
        generations`` (the mean's smoothing and the std's floor: :class:`~.cem.CemSettings`'s)."""
        return CemSettings(
            population=int(self.population),
            generations=int(self.generations),
            elite_frac=float(self.elite_frac),
            sigma0=float(self.sigma0),
        )

    def gradient(self) -> GradientSettings:
        """The gradient search's settings."""
        return GradientSettings(
            starts=int(self.grad_starts),
            steps=int(self.grad_steps),
            lr=float(self.grad_lr),
            width0=float(self.width0),
            width_min=float(self.width_min),
            temperature=float(self.temperature),
            refine_sigma0=float(self.refine_sigma0),
        )

    def adversary(self) -> AdversarySettings:
        """The receding-horizon adversary's settings."""
        return AdversarySettings(
            horizon=int(self.rollout_horizon),
            interior=int(self.rollout_interior),
            directions=int(self.rollout_directions),
            continuation=self.rollout_continuation,
        )

    def as_dict(self) -> dict[str, Any]:
        """Key -> value in table order (JSON-ready)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    def toml(self) -> str:
        """The resolved ``[worstcase]`` table (the keys that are set)."""
        return "\n[worstcase]\n" + "".join(
            f"{k} = {json.dumps(v)}\n" for k, v in self.as_dict().items() if v is not None
        )


#: the keys of the [worstcase] table, in order
WORSTCASE_KEYS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(WorstCaseOptions))


def option_error(name: str, value: Any) -> str | None:
    """What is allowed for option ``name`` unless ``value`` is (``None``: it is allowed)."""
    return field_check(WorstCaseOptions, name)(value)


#: key -> validator of the [worstcase] table
_CHECKS = {k: field_check(WorstCaseOptions, k) for k in WORSTCASE_KEYS}


def _options(path: str, values: dict[str, Any], quick_layer: dict[str, Any]) -> WorstCaseOptions:
    """The options of resolved ``values``, their frequency range checked (``quick_layer``: the
    ``[worstcase.quick]`` table applied, ``{}`` for the options without it; it names the key refused)."""
    opts = WorstCaseOptions(**values)
    msg = frequency_error(opts.f_min, opts.f_max)
    if msg is not None:
        at = "worstcase.quick" if "f_max" in quick_layer else "worstcase"
        raise StudyError(f"{path}: {at}.f_max = {opts.f_max!r}: allowed is {msg}")
    return opts


def worstcase_options(path: str, table: Any, *, quick: bool = False) -> WorstCaseOptions:
    """The search options of a study file's ``[worstcase]`` table ``table`` (as parsed; ``{}``
    where the file has none: the defaults), with its ``quick`` sub-table applied with ``quick``.
    Both layers and the options with and without the sub-table are validated either way; raises
    :class:`StudyError` (``FILE: worstcase.key = value: allowed is ...``, with a did-you-mean for
    an unknown key)."""
    read, build = partial(read_layer, path, checks=_CHECKS), partial(_options, path)
    return layered_options(path, "worstcase", table, read=read, build=build, quick=quick)
