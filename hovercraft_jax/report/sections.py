"""One run folder as a section of the report: what was run, its verdicts, tables, figures,
warnings and the command that reproduces it, read through the run-folder API
(:func:`~hovercraft_jax.study.run_folder.load_run`) and nothing else."""

from __future__ import annotations

import base64
import datetime as _dt
import re
import shlex
import tomllib
from dataclasses import dataclass
from typing import Any

from ..study.reading import run_file_bytes
from ..study.run_folder import STUDY_FILE, Run, RunFolderError
from .tables import Table, csv_table, facts_table
from .verdicts import VerdictRow, verdicts

__all__ = ["Figure", "RunSection", "run_section", "COMMAND_OF_KIND"]

#: the command that writes each kind of run folder
COMMAND_OF_KIND = {
    "sweep": "sweep",
    "theorem6": "check-theorem6",
    "worst-case": "worst-case",
    "tail": "tail",
    "tune": "tune",
    "replay": "replay",
    "calibrate": "calibrate",
    "simulate": "simulate",
    "bench": "bench",
    "sensitivity": "sensitivity",
    "certify": "certify",
}
#: kinds whose command takes the study file first and ``--out DIR`` (a command can be rebuilt)
_STUDY_FIRST = ("sweep", "tune", "sensitivity", "certify")
#: provenance fields shown, in order (meta.json name -> shown name)
_VERSIONS = (
    ("package", "hovercraft-jax"),
    ("jax", "JAX"),
    ("jaxlib", "jaxlib"),
    ("numpy", "NumPy"),
    ("python", "Python"),
)
_MACHINE = (
    ("cpu", "CPU"),
    ("backend", "backend"),
    ("device", "device"),
    ("devices", "devices"),
    ("cpu_count", "CPU cores"),
)
#: text files shown whole (folded), besides study.toml
_TEXT_SUFFIXES = (".md", ".toml", ".txt")


@dataclass(frozen=True)
class Figure:
    """An embedded figure: its file ``name``, ``mime`` type and ``data`` (base64 for a PNG, the
    markup itself for an SVG)."""

    name: str
    mime: str
    data: str


@dataclass(frozen=True)
class RunSection:
    """A run folder as the report shows it (the template's input)."""

    anchor: str
    title: str
    kind: str
    path: str
    description: str
    complete: bool
    facts: tuple[tuple[str, str], ...]
    study_text: str | None
    verdicts: tuple[VerdictRow, ...]
    no_verdict: str
    tables: tuple[Table, ...]
    texts: tuple[tuple[str, str], ...]
    figures: tuple[Figure, ...]
    warnings: tuple[str, ...]
    reproduce: str
    reproduce_note: str


def _wall_time(run: Run) -> str:
    wall = run.meta.fields.get("wall_s")
    if isinstance(wall, (int, float)):
        return f"{float(wall):.1f} s"
    try:
        start = _dt.datetime.fromisoformat(str(run.meta.started).replace("Z", "+00:00"))
        end = _dt.datetime.fromisoformat(str(run.meta.finished).replace("Z", "+00:00"))
    except ValueError:
        return "not recorded"
    return f"{(end - start).total_seconds():.0f} s (started to finished)"


def _dates(run: Run) -> str:
    started, finished = run.meta.started, run.meta.finished
    if started is None and finished is None:
        return "not recorded"
    return f"{started or 'not recorded'} to {finished or 'not finished'}"


def _facts(run: Run) -> list[tuple[str, str]]:
    f = run.meta.fields
    commit = run.meta.git_commit or "not recorded"
    if f.get("git_dirty"):
        commit += " (with uncommitted changes)"
    versions = ", ".join(f"{shown} {f[k]}" for k, shown in _VERSIONS if f.get(k) is not None)
    machine = ", ".join(f"{shown} {f[k]}" for k, shown in _MACHINE if f.get(k) is not None)
    precision = {True: "float64 (--x64)", False: "float32", None: "not recorded"}[run.meta.x64]
    return [
        ("kind", run.kind),
        ("folder", str(run.path)),
        ("complete", "yes" if run.meta.complete else "NO: the run did not finish"),
        ("command", shlex.join(run.meta.command) if run.meta.command else "not recorded"),
        ("study file", str(run.path / STUDY_FILE) if STUDY_FILE in run.files else "none"),
        ("versions", versions or "not recorded"),
        ("git commit", commit),
        ("date (UTC)", _dates(run)),
        ("wall time", _wall_time(run)),
        ("machine", machine or "not recorded"),
        ("precision", precision),
        ("seed", "see the study file" if f.get("seed") is None else str(f["seed"])),
    ]


def _reproduce(run: Run) -> tuple[str, str]:
    """The command that reproduces the run, and a note on where it comes from."""
    if run.meta.command:
        return shlex.join(run.meta.command), "as recorded in meta.json"
    if run.kind in _STUDY_FIRST and STUDY_FILE in run.files:
        words = ["hovercraft-mc", COMMAND_OF_KIND[run.kind], str(run.path / STUDY_FILE), "--out", "NEW_DIR"]
        words += ["--x64"] if run.meta.x64 else []
        return shlex.join(words), "rebuilt from the folder's resolved study (its meta.json records no command)"
    return (
        f"hovercraft-mc {COMMAND_OF_KIND[run.kind]} ... --out NEW_DIR",
        "meta.json records no command; the settings are in the folder's study.toml and meta.json",
    )


def _description(run: Run) -> str:
    text = run.study_text()
    if text is None:
        return ""
    try:
        study = tomllib.loads(text).get("study", {})
    except tomllib.TOMLDecodeError as exc:
        raise RunFolderError(f"{run.path / STUDY_FILE}: unreadable ({exc})") from None
    return str(study.get("description", ""))


def _figures(run: Run) -> list[Figure]:
    names = list(run.meta.figures) + [n for n in run.files if n.endswith((".png", ".svg"))]
    out = []
    for name in dict.fromkeys(n for n in names if n in run.files):
        if name.endswith(".svg"):
            out.append(Figure(name, "image/svg+xml", re.sub(r"<\?xml[^>]*\?>", "", run.text(name))))
        else:
            data = base64.b64encode(run_file_bytes(run, name)).decode("ascii")
            out.append(Figure(name, "image/png", data))
    return out


def _tables(run: Run) -> list[Table]:
    tables = [csv_table(n, run.table(n)) for n in run.files if n.endswith(".csv") and not n.startswith("cells/")]
    for n in run.files:
        if n.endswith(".json") and not n.startswith("cells/"):
            t = facts_table(n, run.json(n))
            if t is not None:
                tables.append(t)
    meta_facts = facts_table("meta.json (the command's own fields)", _own_fields(run.meta.fields), depth=3)
    return tables + ([meta_facts] if meta_facts is not None else [])


def _own_fields(fields: Any) -> dict[str, Any]:
    skip = {k for k, _ in _VERSIONS + _MACHINE} | {
        "kind", "complete", "command", "started", "finished", "warnings", "x64", "git_commit", "git_dirty",
        "figures", "outputs", "inputs",
    }  # fmt: skip
    return {k: v for k, v in fields.items() if k not in skip}


def run_section(run: Run, index: int) -> RunSection:
    """The report's section of run folder ``run`` (``index``: its place in the report, for the anchor)."""
    found, none = verdicts(run)
    reproduce, note = _reproduce(run)
    texts = tuple(
        (n, run.text(n)) for n in run.files if n.endswith(_TEXT_SUFFIXES) and n != STUDY_FILE and "/" not in n
    )
    return RunSection(
        anchor=f"run-{index}",
        title=f"{run.kind}: {run.path}",
        kind=run.kind,
        path=str(run.path),
        description=_description(run),
        complete=run.meta.complete,
        facts=tuple(_facts(run)),
        study_text=run.study_text(),
        verdicts=tuple(found),
        no_verdict=none,
        tables=tuple(_tables(run)),
        texts=texts,
        figures=tuple(_figures(run)),
        warnings=run.meta.warnings,
        reproduce=reproduce,
        reproduce_note=note,
    )
