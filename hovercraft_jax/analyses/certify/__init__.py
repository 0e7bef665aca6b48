"""A certified ultimate bound, built from sound parts: :mod:`.interval` (float64 interval
arithmetic with outward rounding, the enclosures of ``sin``, ``cos``, ``sqrt``, ``exp``, and the
mean-value form); :mod:`.run` (the ``certify`` command's work: per reduced cell the candidate set,
the invariance check of :mod:`.invariance` and the gate over the fallback levels); :mod:`.export`
(a level's certificate, as the independent re-checker reads it); :mod:`.save` (a certify run's
files, through the run folder)."""

from .export import CERTIFICATE_FORMAT, LEAF_RULE, certificate_arrays, certificate_document
from .interval import TRANSCENDENTAL_ULPS, FloatInterval, icos, iexp, ihull, isin, isqr, isqrt, mean_value
from .invariance import CheckSettings
from .run import (
    CellCertificate,
    CertifyOptions,
    CertifyPlan,
    LevelResult,
    adversary_found,
    certify_cell,
    certify_level,
    certify_plan,
    interval_text,
    random_found,
    scaled,
)
from .save import (
    CERTIFICATES,
    CERTIFY_FORMAT,
    CERTIFY_KIND,
    CERTIFY_OUTPUTS,
    FAILING_COLUMNS,
    certificate_folder,
    certify_document,
    certify_fields,
    certify_folder,
    failing_rows,
    found_lower,
    open_certify,
    quoted_interval,
    read_certify,
    save_certify,
)

__all__ = [
    "TRANSCENDENTAL_ULPS",
    "FloatInterval",
    "icos",
    "iexp",
    "ihull",
    "isin",
    "isqr",
    "isqrt",
    "mean_value",
    "CheckSettings",
    "CertifyOptions",
    "LevelResult",
    "CellCertificate",
    "CertifyPlan",
    "certify_plan",
    "certify_level",
    "certify_cell",
    "scaled",
    "random_found",
    "adversary_found",
    "interval_text",
    "CERTIFICATE_FORMAT",
    "LEAF_RULE",
    "certificate_document",
    "certificate_arrays",
    "CERTIFY_KIND",
    "CERTIFY_FORMAT",
    "CERTIFY_OUTPUTS",
    "CERTIFICATES",
    "FAILING_COLUMNS",
    "certificate_folder",
    "found_lower",
    "quoted_interval",
    "certify_fields",
    "certify_folder",
    "open_certify",
    "certify_document",
    "failing_rows",
    "save_certify",
    "read_certify",
]
