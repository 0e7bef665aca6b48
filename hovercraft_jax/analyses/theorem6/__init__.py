"""Theorem 6 checker: run the sweeps of ``studies/theorem6/``, turn per-vehicle results
into evidence for the seven claims of MODEL.md §6 and a verdict for each.

Split by claim: each claim has one module that holds its pure verdict rule (NumPy in,
:class:`Verdict` out), its sensitivity variants and its registry entry (:class:`Claim`:
evaluation on the sweeps, note, Markdown evidence table, figure name):

* :mod:`.claim1_boundedness` (:func:`rule_boundedness`), :mod:`.claim2_level`
  (:func:`rule_monotone`), :mod:`.claim3_floor` (:func:`rule_floor`, :func:`floor_envelope`),
  :mod:`.claim4_smallness` (:func:`rule_smallness`), :mod:`.claim5_tradeoff`
  (:func:`rule_tradeoff`, :func:`region_of_attraction`), :mod:`.claim6_dfeasibility`
  (:func:`rule_dfeasibility`), :mod:`.claim7_transient` (:func:`rule_transient`).

What they share:

* :mod:`.definitions`: the pre-registered thresholds (:class:`Thresholds`, :data:`DEFAULT`),
  the committed domains, what a :class:`Variant` is and the sequential :data:`QUICK_PLAN`.
* :mod:`.verdict`: what every rule builds its verdict with (:class:`Verdict`,
  :func:`combine_verdicts`, :func:`bound_ci`, :func:`significantly_below`, :func:`json_float`);
  :mod:`.claim`: what a registry entry is (:class:`Claim`, :class:`ClaimOutcome`);
  :mod:`.text`: the short number and table formats of the evidence.
* :mod:`.sweeps`: the sub-study sweeps (:class:`SweepData`, :func:`run_sweeps`);
  :mod:`.sequential`: the quick check (:func:`run_sequential`).
* :mod:`.claims`: the registry :data:`CLAIMS` and the sensitivity :data:`VARIANTS`, assembled
  from the seven claim modules, and :func:`evaluate_theorem6`.
* :mod:`.report`: ``theorem6.json`` / ``theorem6.md`` and :func:`check_theorem6` (its
  :class:`Theorem6Options`), which writes them into a run folder of kind ``"theorem6"``;
  :mod:`.supremum`: the report's section on the bound's supremum and tail.

The earlier module paths ``data``, ``rules``, ``rules_bound``, ``rules_region``, ``bound_claims``
and ``region_claims`` still import, with a warning naming the new home.
"""

from ...util.moved import renamed_names
from .claim import Claim, ClaimOutcome
from .claim1_boundedness import BOUNDEDNESS, BOUNDEDNESS_VARIANTS, rule_boundedness
from .claim2_level import LEVEL, LEVEL_VARIANTS, rule_monotone
from .claim3_floor import FLOOR, FLOOR_VARIANTS, floor_envelope, rule_floor
from .claim4_smallness import SMALLNESS, SMALLNESS_VARIANTS, rule_smallness
from .claim5_tradeoff import TRADEOFF, TRADEOFF_VARIANTS, region_of_attraction, rule_tradeoff, tradeoff_domain
from .claim6_dfeasibility import DFEASIBILITY, DFEASIBILITY_VARIANTS, edge_domain, rule_dfeasibility
from .claim7_transient import TRANSIENT, TRANSIENT_VARIANTS, rule_transient
from .claims import (
    CLAIMS,
    VARIANTS,
    ClaimResult,
    Sensitivity,
    Theorem6Report,
    claim_by_number,
    evaluate_claim,
    evaluate_theorem6,
)
from .definitions import (
    CLAIM_STUDIES,
    DEFAULT,
    QUICK_PLAN,
    STUDY_NAMES,
    VERDICTS,
    SequentialPlan,
    Thresholds,
    Variant,
)
from .report import Theorem6Options, check_theorem6, render_markdown, write_theorem6_report
from .sequential import SequentialRun, run_sequential
from .sweeps import SweepData, default_studies_dir, derive_seed, load_sub_studies, run_sweeps, sweep_data
from .verdict import Verdict, bound_ci, combine_verdicts, json_float, significantly_below

__all__ = [
    "BOUNDEDNESS",
    "BOUNDEDNESS_VARIANTS",
    "CLAIMS",
    "CLAIM_STUDIES",
    "DEFAULT",
    "DFEASIBILITY",
    "DFEASIBILITY_VARIANTS",
    "FLOOR",
    "FLOOR_VARIANTS",
    "LEVEL",
    "LEVEL_VARIANTS",
    "QUICK_PLAN",
    "SMALLNESS",
    "SMALLNESS_VARIANTS",
    "STUDY_NAMES",
    "TRADEOFF",
    "TRADEOFF_VARIANTS",
    "TRANSIENT",
    "TRANSIENT_VARIANTS",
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
    "edge_domain",
    "evaluate_theorem6",
    "evaluate_claim",
    "floor_envelope",
    "json_float",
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
    "significantly_below",
    "sweep_data",
    "tradeoff_domain",
    "write_theorem6_report",
]

#: names renamed for what they are: the old ones still import, with a warning
__getattr__ = renamed_names(
    __name__,
    {"evaluate": "evaluate_theorem6", "write_report": "write_theorem6_report", "combine": "combine_verdicts"},
    globals(),
)
