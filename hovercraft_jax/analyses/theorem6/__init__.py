"""Theorem 6 checker: run the sweeps of ``studies/theorem6/``, turn per-vehicle results
into evidence for the seven claims of MODEL.md §6 and a verdict for each.

* :mod:`.definitions`: thresholds, constants and the per-vehicle definitions (lost,
  converged, bound, settling).
* :mod:`.rules`: the pure verdict rules (NumPy in, :class:`Verdict` out) and :func:`combine`.
* :mod:`.data`: :class:`SweepData` and :func:`run_sweeps`.
* :mod:`.claims`: the registry :data:`CLAIMS` (one :class:`Claim` per claim, defined in
  :mod:`.bound_claims` and :mod:`.region_claims`) and :func:`evaluate`.
* :mod:`.report`: ``theorem6.json`` / ``theorem6.md`` and :func:`check_theorem6`.
"""

from .claim import Claim, ClaimOutcome
from .claims import CLAIMS, ClaimResult, Theorem6Report, claim_by_number, evaluate
from .data import SweepData, default_studies_dir, run_sweeps
from .definitions import (
    BOUNDED_TOL,
    BREAK_JUMP,
    BREAK_LOST,
    CONF,
    CONVERGED_REL,
    CONVERGED_ULT,
    CP_CONF,
    EDGE_MARGIN,
    MATERIAL,
    MIN_N,
    N_BOOT,
    NOMINAL_LEVEL,
    Q_BOUND,
    ROA_PROB,
    SETTLE_FACTOR,
    STUDY_NAMES,
    VERDICTS,
)
from .report import check_theorem6, render_markdown, write_report
from .rules import (
    Verdict,
    breakdown_level_per_doubling,
    combine,
    region_of_attraction,
    rule_boundedness,
    rule_dfeasibility,
    rule_floor,
    rule_monotone,
    rule_smallness,
    rule_tradeoff,
    rule_transient,
)

__all__ = [
    "BOUNDED_TOL",
    "BREAK_JUMP",
    "BREAK_LOST",
    "CLAIMS",
    "CONF",
    "CONVERGED_REL",
    "CONVERGED_ULT",
    "CP_CONF",
    "EDGE_MARGIN",
    "MATERIAL",
    "MIN_N",
    "N_BOOT",
    "NOMINAL_LEVEL",
    "Q_BOUND",
    "ROA_PROB",
    "SETTLE_FACTOR",
    "STUDY_NAMES",
    "VERDICTS",
    "Claim",
    "ClaimOutcome",
    "ClaimResult",
    "SweepData",
    "Theorem6Report",
    "Verdict",
    "breakdown_level_per_doubling",
    "check_theorem6",
    "claim_by_number",
    "combine",
    "default_studies_dir",
    "evaluate",
    "region_of_attraction",
    "render_markdown",
    "rule_boundedness",
    "rule_dfeasibility",
    "rule_floor",
    "rule_monotone",
    "rule_smallness",
    "rule_tradeoff",
    "rule_transient",
    "run_sweeps",
    "write_report",
]
