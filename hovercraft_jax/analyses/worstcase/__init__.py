"""Worst-case search (falsification): the admissible disturbance that maximises the
ultimate error of one sweep cell.

``space`` (:class:`SearchSpace`: a search vector ``z`` in R^D and the ``parametric``
disturbance it decodes to), ``problem`` (:func:`make_problem`: one vehicle's fixed draws;
:func:`evaluate`: the batched objective), ``cem`` (the cross-entropy optimiser),
``options`` (the study file's ``[worstcase]`` table), ``run`` (the ``worst-case``
command's work and files).
"""

from .cem import CEMResult, Generation, cem
from .options import WORSTCASE_KEYS, WorstCaseOptions, option_error, read_worstcase_study
from .problem import Problem, Trace, evaluate, make_problem, scan_constant, worst_trace
from .run import CellResult, Quantiles, csv_text, npz_path, run_worst_case, search_cell, write_cell, write_tables
from .space import SearchSpace, constant_params, frequency_error

__all__ = [
    "CEMResult",
    "Generation",
    "cem",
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
