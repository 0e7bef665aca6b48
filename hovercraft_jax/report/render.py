"""The report as one self-contained HTML file: the sections of :mod:`.sections` through the
package's Jinja2 template (``templates/report.html.j2``, autoescaped, its CSS inline), every
figure embedded, no external URL."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import jinja2

from ..study.run_folder import Run, load_run
from ..util.io import atomic_write_text
from ..util.provenance import package_version
from .sections import RunSection, run_section

__all__ = ["render_report", "write_html_report", "report_title", "ReportError"]

TEMPLATE = "report.html.j2"


class ReportError(ValueError):
    """A report cannot be made (one line: which input, what is allowed)."""


def _environment() -> jinja2.Environment:
    return jinja2.Environment(
        loader=jinja2.PackageLoader("hovercraft_jax.report", "templates"),
        autoescape=jinja2.select_autoescape(["html", "j2"], default=True),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
    )


def report_title(sections: Sequence[RunSection]) -> str:
    """The page title: ``hovercraft-mc report: TITLE`` of one run, or of the count of several."""
    if len(sections) == 1:
        return f"hovercraft-mc report: {sections[0].title}"
    return f"hovercraft-mc report: {len(sections)} runs"


def render_report(runs: Sequence[Run | str | os.PathLike[str]]) -> str:
    """One self-contained HTML page of the run folders ``runs`` (each a :class:`Run` of
    :func:`~hovercraft_jax.study.run_folder.load_run`, or its path), in order, with a table of
    contents: what was run, its verdicts, tables with intervals, figures (base64 PNG, inline
    SVG), warnings and the command that reproduces it.  :class:`ReportError` without runs; a
    folder that is no run folder raises the run folder's one-line error."""
    if not runs:
        raise ReportError("no run folder given; allowed is one or more --out folders of hovercraft-mc commands")
    loaded = [r if isinstance(r, Run) else load_run(r) for r in runs]
    sections = [run_section(r, i) for i, r in enumerate(loaded)]
    template = _environment().get_template(TEMPLATE)
    return template.render(title=report_title(sections), sections=sections, version=package_version())


def write_html_report(path: str | os.PathLike[str], html: str, *, force: bool = False) -> Path:
    """Write report ``html`` to ``path`` (atomically); an existing file is refused without
    ``force`` (:class:`ReportError`, one line), as is a folder or a missing parent folder."""
    path = Path(path)
    if path.is_dir():
        raise ReportError(f"--out = {str(path)!r}: is a folder; allowed is an HTML file path")
    if path.exists() and not force:
        raise ReportError(f"--out = {str(path)!r}: exists; allowed is a new file, or --force to replace it")
    if not path.parent.is_dir():
        raise ReportError(f"--out = {str(path)!r}: no folder {str(path.parent)!r}; allowed is a path in a folder")
    atomic_write_text(path, html)
    return path
