"""Theorem 6 checker: run the sweeps of ``studies/theorem6/``, turn per-vehicle results
into evidence for the seven claims of MODEL.md §6 and a verdict for each.

* :mod:`.definitions`: the pre-registered rules — every threshold (:class:`Thresholds`), the
  committed domains, the sensitivity :data:`VARIANTS` and the sequential :data:`QUICK_PLAN`.
* :mod:`.rules`, :mod:`.rules_bound`, :mod:`.rules_region`: the pure verdict rules (NumPy in,
  :class:`Verdict` out).
* :mod:`.data`: :class:`SweepData` and :func:`run_sweeps`; :mod:`.sequential`: the quick check.
* :mod:`.claims`: the registry :data:`CLAIMS` (one :class:`Claim` per claim, defined in
  :mod:`.bound_claims` and :mod:`.region_claims`) and :func:`evaluate`.
* :mod:`.report`: ``theorem6.json`` / ``theorem6.md`` and :func:`check_theorem6` (its
  :class:`Theorem6Options`), which writes them into a run folder of kind ``"theorem6"``.
"""

from ...util.moved import renamed_names
from .claim import Claim, ClaimOutcome
from .claims import CLAIMS, ClaimResult, Sensitivity, Theorem6Report, claim_by_number, evaluate_claim, evaluate_theorem6
from .data import SweepData, default_studies_dir, derive_seed, load_sub_studies, run_sweeps, sweep_data
from .definitions import (
    CLAIM_STUDIES,
    DEFAULT,
    QUICK_PLAN,
    STUDY_NAMES,
    VARIANTS,
    VERDICTS,
    SequentialPlan,
    Thresholds,
    Variant,
)
from .report import Theorem6Options, check_theorem6, render_markdown, write_theorem6_report
from .rules import Verdict, bound_ci, combine_verdicts, rule_boundedness, rule_monotone, rule_transient
from .rules_bound import floor_envelope, rule_floor, rule_smallness
from .rules_region import region_of_attraction, rule_dfeasibility, rule_tradeoff
from .sequential import SequentialRun, run_sequential

__all__ = [
    "CLAIMS",
    "CLAIM_STUDIES",
    "DEFAULT",
    "QUICK_PLAN",
    "STUDY_NAMES",
    "VARIANTS",
    "VERDICTS",
    "Claim",
    "ClaimOutcome",
    "ClaimResult",
    "Sensitivity",
    "SequentialPlan",
    "SequentialRun",
    "SweepData",
    "Theorem6Options",
    "Theorem6Report",
    "Thresholds",
    "Variant",
    "Verdict",
    "bound_ci",
    "check_theorem6",
    "claim_by_number",
    "combine_verdicts",
    "default_studies_dir",
    "derive_seed",
    "evaluate_theorem6",
    "evaluate_claim",
    "floor_envelope",
    "load_sub_studies",
    "region_of_attraction",
    "render_markdown",
    "rule_boundedness",
    "rule_dfeasibility",
    "rule_floor",
    "rule_monotone",
    "rule_smallness",
    "rule_tradeoff",
    "rule_transient",
    "run_sequential",
    "run_sweeps",
    "sweep_data",
    "write_theorem6_report",
]

#: names renamed for what they are: the old ones still import, with a warning
__getattr__ = renamed_names(
    __name__,
    {"evaluate": "evaluate_theorem6", "write_report": "write_theorem6_report", "combine": "combine_verdicts"},
    globals(),
)
