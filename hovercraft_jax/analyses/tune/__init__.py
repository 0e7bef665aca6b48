"""Robust gain design: tune the gains to minimise a Monte Carlo statistic of the error (worst
over a study's cells) subject to convergence, validated on fresh draws; the Remark 7 front.

``options`` (the study file's ``[tune]`` table), ``search`` (:class:`GainSpace`: log-scaled
gains in the unit cube; :func:`cmaes`: CMA-ES through pycma), ``problem`` (candidates scored
on every cell under common random numbers; objective, constraint, penalty), ``validate``
(fresh draws, confidence intervals), ``run`` (the ``tune`` command's work and its tables),
``output`` (its files through a run folder, its ``meta.json`` fields and its figures' data).
"""

from ...util.moved import renamed_names
from .options import BOUND_FACTOR, OBJECTIVES, TUNE_KEYS, TuneOptions, gain_bounds, tune_option_error
from .output import (
    ParetoSeries,
    SearchSeries,
    ValidationSeries,
    figure_names,
    open_fields,
    output_names,
    pareto_fields,
    pareto_series,
    save_pareto,
    save_tune,
    search_series,
    tune_fields,
    validation_series,
)
from .problem import (
    Evaluation,
    TuneProblem,
    evaluate_gains,
    make_tune_problem,
    objective_quantile,
    vehicle_values,
    with_offset,
)
from .run import (
    ParetoPoint,
    TuneResult,
    candidate_rows,
    pareto_front,
    pareto_rows,
    tune,
    tune_work,
    tuned_toml,
    validation_rows,
)
from .search import GainSpace, Scores, SearchResult, TuneGeneration, cmaes, round_gains
from .validate import CellValidation, Validation, objective_ci, validate, validation_seed

__all__ = [
    "BOUND_FACTOR",
    "OBJECTIVES",
    "TUNE_KEYS",
    "TuneOptions",
    "gain_bounds",
    "tune_option_error",
    "Evaluation",
    "TuneProblem",
    "evaluate_gains",
    "make_tune_problem",
    "objective_quantile",
    "vehicle_values",
    "with_offset",
    "ParetoPoint",
    "TuneResult",
    "candidate_rows",
    "tune_work",
    "pareto_front",
    "pareto_rows",
    "tune",
    "tuned_toml",
    "validation_rows",
    "ParetoSeries",
    "SearchSeries",
    "ValidationSeries",
    "figure_names",
    "open_fields",
    "output_names",
    "pareto_fields",
    "pareto_series",
    "save_pareto",
    "save_tune",
    "search_series",
    "tune_fields",
    "validation_series",
    "GainSpace",
    "TuneGeneration",
    "Scores",
    "SearchResult",
    "cmaes",
    "round_gains",
    "CellValidation",
    "Validation",
    "objective_ci",
    "validate",
    "validation_seed",
]

#: names renamed for what they are: the old ones still import, with a warning
__getattr__ = renamed_names(
    __name__,
    {"evaluate": "evaluate_gains", "make_problem": "make_tune_problem", "Generation": "TuneGeneration"},
    globals(),
)
