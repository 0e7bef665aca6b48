"""Worst-case search (falsification): the admissible disturbance that maximises the
ultimate error of one sweep cell.

``space`` (:class:`SearchSpace`: a search vector ``z`` in R^D and the ``parametric``
disturbance it decodes to; :class:`NoiseSpace`, :class:`JointSpace`: the noise too),
``compare`` (random / CEM / gradient + CEM at equal budgets, the constant-bias baseline,
falsification statistics), ``replay`` (re-simulate a stored worst case), ``problem``
(:func:`make_problem`: one vehicle's fixed draws;
:func:`evaluate`: the batched objective), ``cem`` (the cross-entropy optimiser),
``adversary`` (the receding-horizon adversary that plays every sample), ``realisation`` (a
stored realisation and its admissibility), ``options`` (the study file's ``[worstcase]``
table), ``run`` (the ``worst-case`` command's work, and its run folder read back), ``save`` (the run folder written),
``run_figure_data`` (a worst-case run folder read into the figures' data).
"""

from ...util.moved import renamed_names
from .adversary import AdversaryRun, AdversarySettings, admissibility_errors, adversary
from .cem import CemGeneration, CEMResult, CemSettings, cem, stalled
from .compare import (
    GRAD_COST,
    REQUIREMENT_FACTOR,
    REQUIREMENTS,
    Budget,
    MethodComparison,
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
from .methods import METHODS, GradientSettings
from .options import (
    WORSTCASE_KEYS,
    WorstCaseOptions,
    default_search,
    option_error,
    resolve_search,
)
from .problem import (
    Problem,
    Trace,
    evaluate_candidates,
    make_worstcase_problem,
    smooth_objective,
    trace_of,
    worst_trace,
)
from .realisation import Realisation, realisation_of
from .rerun import oracle_rerun, rerun_stored
from .run import (
    TABLES,
    CellResult,
    Quantiles,
    cell_label,
    cell_search,
    npz_name,
    read_worstcase_rows,
    run_worst_case,
    search_cell,
    stored_study,
    worstcase_run,
)
from .run_figure_data import MethodsPanelData, SearchPanelData, WorstCaseFigureData, worstcase_figure_data
from .save import WorstCaseOutput, resolved_toml, stale_outputs, write_tables, write_worst_case, write_worstcase_cell
from .space import JointSpace, NoiseSpace, SearchSpace, bias_params, constant_params, frequency_error

__all__ = [
    "AdversarySettings",
    "AdversaryRun",
    "admissibility_errors",
    "adversary",
    "realisation_of",
    "oracle_rerun",
    "CEMResult",
    "SearchProbe",
    "probe_search",
    "search_costs",
    "GRAD_COST",
    "METHODS",
    "REQUIREMENT_FACTOR",
    "REQUIREMENTS",
    "Budget",
    "MethodComparison",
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
    "rerun_stored",
    "Realisation",
    "JointSpace",
    "NoiseSpace",
    "bias_params",
    "CemGeneration",
    "CemSettings",
    "cem",
    "stalled",
    "default_search",
    "resolve_search",
    "cell_search",
    "WORSTCASE_KEYS",
    "WorstCaseOptions",
    "option_error",
    "Problem",
    "Trace",
    "evaluate_candidates",
    "make_worstcase_problem",
    "worst_trace",
    "CellResult",
    "Quantiles",
    "TABLES",
    "WorstCaseOutput",
    "cell_label",
    "npz_name",
    "read_worstcase_rows",
    "resolved_toml",
    "run_worst_case",
    "search_cell",
    "stale_outputs",
    "stored_study",
    "worstcase_run",
    "write_worstcase_cell",
    "write_tables",
    "write_worst_case",
    "SearchPanelData",
    "MethodsPanelData",
    "WorstCaseFigureData",
    "worstcase_figure_data",
    "SearchSpace",
    "constant_params",
    "frequency_error",
]

#: names renamed for what they are: the old ones still import, with a warning
__getattr__ = renamed_names(
    __name__,
    {
        "Generation": "CemGeneration",
        "Comparison": "MethodComparison",
        "figure_data": "worstcase_figure_data",
        "evaluate": "evaluate_candidates",
        "make_problem": "make_worstcase_problem",
        "oracle_replay": "oracle_rerun",
        "replay": "rerun_stored",
        "write_cell": "write_worstcase_cell",
    },
    globals(),
)
