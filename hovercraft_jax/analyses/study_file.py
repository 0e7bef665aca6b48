"""One door for a study file: every table in it validated, whichever command reads it.

A study file holds the study's own tables (``[study]``, ``[scenario]``, ``[sweep]``,
``[figures]``, ``[quick]``: :func:`~hovercraft_jax.study.parse.parse_study`) and the analysis
tables (:data:`~hovercraft_jax.study.schema.ANALYSIS_TABLES`: ``[tune]``, ``[worstcase]``,
``[sensitivity]``),
whose keys only their analysis knows.  Every command reads its study file here, so a typo in
any table is refused (one :class:`~hovercraft_jax.study.schema.StudyError` line, exit 2) by
every command, not only by the one that uses the table.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..study.build import build_cell
from ..study.parse import Study, parse_study, quick_applies
from ..study.reading import read_toml
from .sensitivity.options import SensitivityOptions, check_sensitivity_study, sensitivity_options
from .tune.options import TuneOptions, check_tune_study, tune_options
from .worstcase.options import WorstCaseOptions, worstcase_options

__all__ = ["TABLE_OPTIONS", "StudyFile", "read_study_file", "load_study_file"]

#: analysis table -> its analysis' validator ``(path, table as parsed, quick=) -> options``
TABLE_OPTIONS: dict[str, Callable[..., Any]] = {
    "tune": tune_options,
    "worstcase": worstcase_options,
    "sensitivity": sensitivity_options,
}


@dataclass(frozen=True)
class StudyFile:
    """A validated study file: the study, and the options of every analysis table (the table's
    defaults where the file has none; with ``quick`` applied only for the command's own table)."""

    study: Study
    tune: TuneOptions
    worstcase: WorstCaseOptions
    sensitivity: SensitivityOptions


def read_study_file(
    path: str | Path, *, quick: bool = False, overrides: dict[str, Any] | None = None, analysis: str | None = None
) -> StudyFile:
    """Read the study file at ``path`` once and validate every table in it: the study
    (``overrides``: ``[study]`` values from command-line options) and each analysis table with
    its analysis' own validator, ``[NAME.quick]`` sub-tables included whether ``quick`` is given
    or not.  ``analysis``: the table the command runs (``"tune"``, ``"worstcase"``,
    ``"sensitivity"``; None for a command that runs none, as ``sweep``): with ``quick`` its
    quick sub-table is applied, and the study's ``[quick]`` as
    :func:`~hovercraft_jax.study.parse.quick_applies` says (without ``analysis``, ``quick``
    needs a ``[quick]`` table); for ``"tune"``, a tuned gain may not be swept; for
    ``"sensitivity"``, every input group must be one the study draws.  Raises
    :class:`~hovercraft_jax.study.schema.StudyError` (``FILE: table.key = value: allowed is
    ...``) before anything is computed."""
    if analysis is not None and analysis not in TABLE_OPTIONS:
        raise ValueError(f"analysis = {analysis!r}: allowed is None or one of {', '.join(map(repr, TABLE_OPTIONS))}")
    where = str(path)
    data = read_toml(path)
    options = {
        name: validate(where, data.get(name, {}), quick=quick and name == analysis)
        for name, validate in TABLE_OPTIONS.items()
    }
    study = parse_study(data, where, quick=quick_applies(data, quick, analysis), overrides=overrides)
    if analysis == "tune":
        check_tune_study(where, study, options["tune"])
    if analysis == "sensitivity":
        cells = [build_cell(c, study.settings) for c in study.cells()]
        check_sensitivity_study(where, cells, options["sensitivity"])
    return StudyFile(study=study, **options)


def load_study_file(path: str | Path, *, quick: bool = False, overrides: dict[str, Any] | None = None) -> Study:
    """The study of the file at ``path``, every table in it validated (:func:`read_study_file`
    for a command that runs no analysis table: ``sweep``, ``tail``, ``replay``, ``simulate``,
    ``feasibility``); ``quick`` applies its ``[quick]`` table."""
    return read_study_file(path, quick=quick, overrides=overrides).study
