"""Study layer: study files -> typed cells -> Monte Carlo sweeps and their run folders.

``schema`` (the keys, defaults and validators; typed :class:`CellConfig`), ``parse``
(:class:`Study`, reading and writing study files), ``build`` (cells for the Monte Carlo
layer), ``paths`` (waypoint, CSV and Python references), ``run_folder`` (:class:`RunFolder`,
the only door through which a command writes its output folder, and :func:`load_run`, which
reads any of them back), ``store`` (a sweep's layout in its folder: cells, summary), ``sweep``
(running, resuming, figure data), ``verify``
(re-running stored cells) and ``dataset`` (a finished sweep as an ``xarray.Dataset``).  Imports only
:mod:`hovercraft_jax.util`, :mod:`hovercraft_jax.core` and :mod:`hovercraft_jax.mc`.
"""

from ..util.moved import renamed_names
from .build import build_cell, cell_feasibility_margin, cell_margin, check_references, reference_from
from .dataset import load_sweep
from .parse import Study, load_study, parse_study, read_toml, to_toml
from .run_folder import KINDS, Run, RunFolder, RunMeta, load_run
from .schema import CellConfig, FigureSettings, StudyError, StudySettings
from .store import (
    CellHealth,
    CellSummary,
    RunFolderError,
    load_stored_study,
    read_meta,
    read_study_text,
    same_study,
    stored_x64,
)
from .sweep import (
    Progress,
    SweepFigureData,
    SweepResult,
    UltimateSeries,
    cell_summary,
    run_cell_config,
    run_study,
    sweep_figure_data,
)
from .verify import CellCheck, VerifyReport, select_cells, verify_output

__all__ = [
    "KINDS",
    "Run",
    "RunFolder",
    "RunMeta",
    "load_run",
    "StudyError",
    "Study",
    "CellConfig",
    "StudySettings",
    "FigureSettings",
    "load_study",
    "parse_study",
    "read_toml",
    "to_toml",
    "build_cell",
    "cell_margin",
    "cell_feasibility_margin",
    "check_references",
    "reference_from",
    "RunFolderError",
    "CellSummary",
    "CellHealth",
    "same_study",
    "stored_x64",
    "read_meta",
    "read_study_text",
    "load_stored_study",
    "Progress",
    "SweepResult",
    "SweepFigureData",
    "UltimateSeries",
    "cell_summary",
    "run_cell_config",
    "run_study",
    "sweep_figure_data",
    "CellCheck",
    "VerifyReport",
    "select_cells",
    "verify_output",
    "load_sweep",
]

#: names renamed for what they are: the old ones still import, with a warning
__getattr__ = renamed_names(__name__, {"figure_data": "sweep_figure_data"}, globals())
