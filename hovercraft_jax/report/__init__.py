"""The HTML report of run folders: :func:`render_report` makes one self-contained, offline
page of any run folders (every kind of :data:`~hovercraft_jax.study.run_folder.KINDS`), read
through the run-folder API only; :func:`write_report` writes it."""

from __future__ import annotations

from ..util.moved import renamed_names
from .render import ReportError, render_report, report_title, write_html_report
from .sections import COMMAND_OF_KIND, Figure, RunSection, run_section
from .tables import Table, csv_table, facts_table, interval_columns, number_text
from .verdicts import NO_VERDICT, VerdictRow, verdicts

__all__ = [
    "render_report",
    "write_html_report",
    "report_title",
    "ReportError",
    "RunSection",
    "Figure",
    "run_section",
    "COMMAND_OF_KIND",
    "Table",
    "csv_table",
    "facts_table",
    "interval_columns",
    "number_text",
    "VerdictRow",
    "verdicts",
    "NO_VERDICT",
]

#: names renamed for what they are: the old ones still import, with a warning
__getattr__ = renamed_names(__name__, {"write_report": "write_html_report", "Verdict": "VerdictRow"}, globals())
