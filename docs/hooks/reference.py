"""The generated reference pages of the documentation site.

Every page here is written at build time from the code that the tool itself runs, so it cannot
drift from it: the command-line reference from the ``hovercraft-mc`` argparse parsers
(:func:`hovercraft_jax.cli.build_parser`), the study-file reference from the dataclasses whose
fields carry each key's default and validator (:mod:`hovercraft_jax.study.schema` and the
analysis tables' option classes), and the output-file reference from the committed run folders
under ``results/`` (their ``meta.json`` kind, their files and each CSV file's header).

The hook (``docs/hooks/pages.py``) adds these pages to the site and serves what the pages show
but ``docs/`` does not hold (:data:`SERVED`, the committed figures and reports); ``tests/docs/``
calls the same page functions. This module needs no mkdocs.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import re
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from hovercraft_jax.analyses.sensitivity.options import SensitivityOptions
from hovercraft_jax.analyses.tune.options import TuneOptions
from hovercraft_jax.analyses.worstcase.options import WorstCaseOptions
from hovercraft_jax.cli import build_parser, command_table
from hovercraft_jax.mc.summary import SUMMARY_COLUMNS
from hovercraft_jax.study import schema
from hovercraft_jax.study.schema import ANALYSIS_TABLES, PARAMETERS, SECTIONS, FigureSettings, StudySettings

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "results"
#: the committed files the site serves as they are (figures, HTML reports)
COPIED_SUFFIXES = (".png", ".svg", ".html")
#: generated page -> the function that writes it
PAGES = {
    "reference/cli.md": "cli_page",
    "reference/study-file.md": "study_file_page",
    "reference/outputs.md": "outputs_page",
    "reference/reports.md": "reports_page",
}
#: page of the site -> the committed Markdown file it serves as it is (one home for each text)
SERVED = {
    "reference/study-guide.md": ROOT / "studies" / "README.md",
    "explanation/benchmarks.md": RESULTS / "bench" / "benchmarks.md",
    "explanation/benchmark-notes.md": RESULTS / "bench" / "NOTES.md",
    "results/theorem6/theorem6.md": RESULTS / "theorem6" / "theorem6.md",
}
REPORTS = RESULTS / "reports"


def _escape(text: str) -> str:
    s = text.replace("\\", "\\\\").replace("|", "\\|").replace("<", "&lt;").replace("*", "\\*")
    # a bracket that opens no link of ours ("[m]", "[0, 1)") would read as a reference to autorefs
    # (a "[" that ends a part is followed by a code span: the start of a link "[`name`](...)")
    return re.sub(r"\[(?!$)", r"\\[", s)


def cell(text: Any) -> str:
    """``text`` as one Markdown table cell: one line; outside code spans pipes, stars, backslashes
    and brackets escaped and no raw HTML; code spans (which show every character) as they are."""
    parts = " ".join(str(text).split()).split("`")
    return "`".join(part if i % 2 else _escape(part) for i, part in enumerate(parts))


def _table(header: Iterable[str], rows: Iterable[Iterable[Any]]) -> list[str]:
    head = list(header)
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(cell(c) for c in row) + " |" for row in rows]
    return lines + [""]


# --- commands ---------------------------------------------------------------------------------


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(subs[0].choices) if subs else {}


def _argument_name(action: argparse.Action) -> str:
    if action.option_strings:
        names = ", ".join(action.option_strings)
        if action.nargs == 0:
            return names
        metavar = action.metavar or action.dest.upper()
        return f"{names} {' '.join(metavar) if isinstance(metavar, tuple) else metavar}"
    return str(action.metavar or action.dest)


def _default(action: argparse.Action) -> str:
    if action.nargs == 0 or action.default in (None, argparse.SUPPRESS) or action.required:
        return ""
    if isinstance(action.default, list) and not action.default:
        return ""
    return f"`{action.default}`"


def option_rows(parser: argparse.ArgumentParser) -> list[tuple[str, str, str]]:
    """(argument as typed, its default, its help text) of every argument of ``parser`` but
    ``--help`` and the subcommand selector, help text expanded as ``--help`` prints it."""
    formatter = parser._get_formatter()
    rows = []
    for action in parser._actions:
        if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)):
            continue
        text = formatter._expand_help(action) if action.help else ""
        rows.append((f"`{_argument_name(action)}`", _default(action), text))
    return rows


def _command_section(name: str, parser: argparse.ArgumentParser, level: int) -> list[str]:
    lines = [f"{'#' * level} `{name}`", ""]
    if parser.description:
        lines += [cell(parser.description), ""]
    usage = " ".join(parser.format_usage().split())
    lines += ["```", usage.removeprefix("usage: "), "```", ""]
    rows = option_rows(parser)
    if rows:
        lines += _table(["argument", "default", "meaning"], rows)
    for sub_name, sub in _subparsers(parser).items():
        lines += _command_section(f"{name} {sub_name}", sub, level + 1)
    return lines


def cli_page() -> str:
    """The command-line reference: every command of ``hovercraft-mc`` with its usage, its
    description and a table of every option, in ``--help`` order."""
    parser = build_parser(None)
    commands = _subparsers(parser)
    lines = [
        "# Commands",
        "",
        "Generated at build time from the `hovercraft-mc` argparse parsers: what `hovercraft-mc COMMAND "
        "--help` prints, as tables. Bad input exits with status 2 and one line on stderr, before anything "
        "is computed or written; every command that writes takes `--out DIR` and refuses a non-empty "
        "folder unless `--force` (or, for `sweep`, `--resume`). See [Run folders](../how-to/run-folders.md) "
        "for the rules every run folder follows and [Outputs](outputs.md) for the files each command writes.",
        "",
    ]
    lines += _table(
        ["command", "what it does"], [(f"[`{c.name}`](#hovercraft-mc-{c.name})", c.help) for c in command_table()]
    )
    for c in command_table():
        lines += _command_section(f"hovercraft-mc {c.name}", commands[c.name], 2)
    return "\n".join(lines)


# --- study files ------------------------------------------------------------------------------


def _allowed(check: Any) -> str:
    allowed = getattr(check, "allowed", "")
    return allowed if isinstance(allowed, str) else ""


def _shown(default: Any) -> str:
    if default is None:
        return "unset"
    if isinstance(default, tuple):
        default = list(default)
    return f"`{json.dumps(default) if not isinstance(default, str) else json.dumps(default)}`"


def dataclass_rows(cls: Any, prefix: str = "") -> list[tuple[str, str, str, str]]:
    """(key, default, allowed, meaning) of every field of the option dataclass ``cls``, the
    key as a study file writes it (``prefix`` + field name)."""
    rows = []
    for f in dataclasses.fields(cls):
        check = f.metadata.get("check")
        rows.append((f"`{prefix}{f.name}`", _shown(f.default), _allowed(check), f.metadata.get("doc", "")))
    return rows


#: scenario keys the schema defines outside a section dataclass, with their meaning
EXTRA_SCENARIO_DOC = {
    "level": "sets noise.level and disturbance.level together (the noise study's axis)",
    "vehicle.file": "a calibrate output vehicle.toml (relative to the study file): nominal vehicle.*, stderr.*, "
    "actuator.*; [scenario] only",
    "controller": "the control law",
}


def analysis_tables() -> dict[str, tuple[str, Any]]:
    """Analysis table -> (the command that reads it, its option dataclass)."""
    classes = {"worstcase": WorstCaseOptions, "tune": TuneOptions, "sensitivity": SensitivityOptions}
    return {table: (command, classes[table]) for table, command in ANALYSIS_TABLES.items()}


def _scenario_lines() -> list[str]:
    lines = [
        "## `[scenario]`",
        "",
        "Base values by dotted name (`reference.radius = 2.0`, or nested tables). Any of them can be an "
        "axis of `[sweep]` (but `vehicle.file`).",
        "",
    ]
    listed: set[str] = set()
    for prefix, cls in SECTIONS.items():
        lines += [f"### `{prefix}.*`", "", cell((cls.__doc__ or "").strip().split("\n\n")[0]), ""]
        rows = dataclass_rows(cls, prefix + ".")
        lines += _table(["key", "default", "allowed", "meaning"], rows)
        listed |= {r[0].strip("`") for r in rows}
    extra = [k for k in PARAMETERS if k not in listed]
    lines += ["### Other scenario keys", ""]
    rows = [
        (f"`{k}`", _shown(PARAMETERS[k][0]), _allowed(PARAMETERS[k][1]), EXTRA_SCENARIO_DOC.get(k, "")) for k in extra
    ]
    lines += _table(["key", "default", "allowed", "meaning"], rows + pattern_rows())
    return lines


#: families of scenario keys named by a pattern (``PREFIX.NAME``): the schema's constant that holds
#: the prefix, and their meaning
PATTERN_KEYS = {
    "LAW_GAIN_PREFIX": "gain NAME of a plugin control law (its own validator checks it when the law is imported)",
    "LAW_SPREAD_PREFIX": "relative spread of the plugin law's gain NAME (unset: spread.gains)",
}


def pattern_rows() -> list[tuple[str, str, str, str]]:
    """(key, default, allowed, meaning) of each family of pattern keys the schema defines
    (``controller_gains.NAME``, ...): the allowed text is the schema's own check of such a key."""
    rows = []
    for constant, meaning in PATTERN_KEYS.items():
        prefix = getattr(schema, constant, None)
        check = getattr(schema, "law_key_check", None)
        if prefix is None or check is None:
            continue
        rows.append((f"`{prefix}NAME`", "unset", _allowed(check(prefix + "NAME")), meaning))
    return rows


def study_file_page() -> str:
    """The study-file reference: every key of every table with its default, what is allowed
    (the validator's own text, which the one-line errors print) and its meaning."""
    lines = [
        "# Study file keys",
        "",
        "Generated at build time from the dataclasses that validate a study file "
        "(`hovercraft_jax.study.schema` and the analysis tables' option classes): each key, its default, "
        "what is allowed (the text a bad value's one-line error prints: `FILE: key = value: allowed is ...`) "
        "and its meaning. The [study-file guide](study-guide.md) explains them at length, with the rules "
        "that join keys (validation, adaptive sample sizes, paired comparisons, plausibility warnings).",
        "",
        "## `[study]`",
        "",
    ]
    lines += _table(["key", "default", "allowed", "meaning"], dataclass_rows(StudySettings))
    lines += _scenario_lines()
    lines += [
        "## `[sweep]`",
        "",
        "Dotted name -> list of values, for any `[scenario]` name. Numeric axes strictly monotone; in "
        '`study.sweep_mode = "zip"` every axis of the same length.',
        "",
        "## `[figures]`",
        "",
    ]
    lines += _table(["key", "default", "allowed", "meaning"], dataclass_rows(FigureSettings))
    lines += [
        "## `[quick]`",
        "",
        "What `--quick` applies: any `[study]` key (replacing its value) and `sweep`, a table of axes that "
        "replaces `[sweep]`. `--quick` on a study without it is an error.",
        "",
    ]
    for table, (command, cls) in analysis_tables().items():
        lines += [
            f"## `[{table}]`",
            "",
            f"Read by `hovercraft-mc {command}` (and checked by every command that reads the file). "
            f"`[{table}.quick]` holds the overrides of `--quick`, with the same keys.",
            "",
        ]
        lines += _table(["key", "default", "allowed", "meaning"], dataclass_rows(cls))
    return "\n".join(lines)


# --- outputs ----------------------------------------------------------------------------------


def run_folders(results: Path = RESULTS) -> list[Path]:
    """Every committed run folder under ``results`` (a folder with a ``meta.json``), sorted."""
    return sorted(p.parent for p in results.rglob("meta.json") if "cells" not in p.parts)


def _csv_header(path: Path) -> list[str]:
    with path.open(encoding="utf-8") as f:
        return f.readline().strip().split(",")


def folder_files(folder: Path) -> list[tuple[str, str]]:
    """(file name relative to ``folder``, its CSV columns or '') of a run folder's own files (not
    those of a run folder nested inside it, not cell files)."""
    nested = {p for p in run_folders(folder) if p != folder}
    out = []
    for p in sorted(folder.rglob("*")):
        if not p.is_file() or p.name.startswith(".") or "cells" in p.relative_to(folder).parts:
            continue
        if any(n in p.parents for n in nested):
            continue
        columns = ", ".join(_csv_header(p)) if p.suffix == ".csv" else ""
        out.append((p.relative_to(folder).as_posix(), columns))
    return out


def _kind(folder: Path) -> str:
    try:
        return str(json.loads((folder / "meta.json").read_text(encoding="utf-8")).get("kind", "?"))
    except (OSError, ValueError):
        return "?"


def outputs_page(results: Path = RESULTS) -> str:
    """The output reference: the `summary.csv` columns, then for every committed run folder under
    ``results`` its kind, its files and each CSV file's columns, read from the folder itself."""
    intro = (Path(__file__).parent / "outputs_intro.md").read_text(encoding="utf-8")
    lines = [intro.replace("{{SUMMARY_COLUMNS}}", ", ".join(f"`{c}`" for c in SUMMARY_COLUMNS)), ""]
    lines += ["## The committed run folders", ""]
    lines += [
        "Each run folder under `results/` (regenerated by `bash results/reproduce.sh`), its kind "
        "(`meta.json`'s `kind`) and its files, CSV columns in order (the swept names come first). "
        "`cells/` of a sweep is not committed.",
        "",
    ]
    for folder in run_folders(results):
        rel = folder.relative_to(results.parent).as_posix()
        lines += [f"### `{rel}` ({_kind(folder)})", ""]
        lines += _table(["file", "columns"], [(f"`{name}`", cols) for name, cols in folder_files(folder)])
    return "\n".join(lines)


def reports_page(reports: Path = REPORTS) -> str:
    """Links to the committed HTML reports (``hovercraft-mc report``), each one self-contained
    and openable offline, with its size."""
    lines = [
        "# HTML reports",
        "",
        "One self-contained HTML file per committed result (`hovercraft-mc report DIR --out FILE.html`): what "
        "was run, the summary tables with their intervals, the verdicts with their rules, every figure and the "
        "command that reproduces it. They open offline; hand one to a colleague.",
        "",
    ]
    found = sorted(reports.glob("*.html")) if reports.is_dir() else []
    rows = [(f"[`{p.name}`](../results/reports/{p.name})", f"{p.stat().st_size / 1e6:.2f} MB") for p in found]
    if rows:
        lines += _table(["report", "size"], rows)
    else:
        lines += ["No report is committed yet: `bash results/reproduce.sh` writes them to `results/reports/`.", ""]
    return "\n".join(lines)
