"""Worst-case search (falsification): the admissible disturbance that maximises the
ultimate error of one sweep cell.

``space`` (:class:`SearchSpace`: a search vector ``z`` in R^D and the ``parametric``
disturbance it decodes to; :class:`NoiseSpace`, :class:`JointSpace`: the noise too),
``compare`` (random / CEM / gradient + CEM at equal budgets, the constant-bias baseline,
falsification statistics), ``replay`` (re-simulate a stored worst case), ``problem``
(:func:`make_problem`: one vehicle's fixed draws;
:func:`evaluate`: the batched objective), ``cem`` (the cross-entropy optimiser),
``options`` (the study file's ``[worstcase]`` table), ``run`` (the ``worst-case``
command's work and files).
"""

from .cem import CEMResult, Generation, cem, stalled
from .compare import (
    GRAD_COST,
    METHODS,
    REQUIREMENT_FACTOR,
    REQUIREMENTS,
    Budget,
    Comparison,
    GradientSettings,
    MethodSummary,
    SearchRun,
    bias_baseline,
    bias_patterns,
    compare_methods,
    gradient_ascent,
    run_method,
    summarise,
    surrogate_gradient,
    true_objective,
)
from .cost import SearchProbe, probe_search, search_costs
from .options import (
    WORSTCASE_KEYS,
    WorstCaseOptions,
    default_search,
    option_error,
    read_worstcase_study,
    resolve_search,
)
from .problem import Problem, Trace, evaluate, make_problem, scan_constant, smooth_objective, trace_of, worst_trace
from .replay import replay
from .run import (
    CellResult,
    Quantiles,
    Realisation,
    cell_search,
    csv_text,
    npz_path,
    run_worst_case,
    search_cell,
    write_cell,
    write_tables,
)
from .space import JointSpace, NoiseSpace, SearchSpace, bias_params, constant_params, frequency_error

__all__ = [
    "CEMResult",
    "SearchProbe",
    "probe_search",
    "search_costs",
    "GRAD_COST",
    "METHODS",
    "REQUIREMENT_FACTOR",
    "REQUIREMENTS",
    "Budget",
    "Comparison",
    "GradientSettings",
    "MethodSummary",
    "SearchRun",
    "bias_baseline",
    "bias_patterns",
    "compare_methods",
    "gradient_ascent",
    "run_method",
    "summarise",
    "surrogate_gradient",
    "true_objective",
    "smooth_objective",
    "trace_of",
    "replay",
    "Realisation",
    "JointSpace",
    "NoiseSpace",
    "bias_params",
    "Generation",
    "cem",
    "stalled",
    "default_search",
    "resolve_search",
    "cell_search",
    "WORSTCASE_KEYS",
    "WorstCaseOptions",
    "option_error",
    "read_worstcase_study",
    "Problem",
    "Trace",
    "evaluate",
    "make_problem",
    "scan_constant",
    "worst_trace",
    "CellResult",
    "Quantiles",
    "csv_text",
    "npz_path",
    "run_worst_case",
    "search_cell",
    "write_cell",
    "write_tables",
    "SearchSpace",
    "constant_params",
    "frequency_error",
]
