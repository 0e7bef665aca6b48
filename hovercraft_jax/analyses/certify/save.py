"""A certify run's files, written through :class:`~hovercraft_jax.study.run_folder.RunFolder` (the
one door to a run folder) and read back by :func:`read_certify`.

Files of a run folder of kind ``certify`` (:data:`CERTIFY_OUTPUTS`):

* ``certify.json`` (:func:`certify_document`): per study cell its label, per level run (in order:
  the study's own level, then each fallback level below it, up to the first that closes) the
  check's verdict and size, the lower bounds beside it, the largest level that closes and the
  quoted interval ``sup ||e|| in [found, U] m`` (marked loose when ``U > 2 found``);
* ``failing_cells.csv`` (:func:`failing_rows`): one row per failing cell per level
  (:data:`FAILING_COLUMNS`), only the header when no cell fails;
* ``certificates/cell<I>-level<L>/certificate.json`` and ``certificate.npz``: the exported
  certificate of each level's check (:mod:`.export`), one folder per level, which the independent
  re-checker reads (``python -m tests.analyses.certify_recheck FOLDER``);
* ``certify.png`` (the figure, drawn by ``hovercraft_jax.figures.certify``), ``study.toml`` and
  ``meta.json``.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from ...study.parse import Study, input_files
from ...study.run_folder import RunFolder, RunFolderError, load_run
from .export import certificate_arrays, certificate_document
from .run import CellCertificate, CertifyOptions, LevelResult, interval_text

__all__ = [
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

#: the run folder's kind (``meta.json``'s ``kind``)
CERTIFY_KIND = "certify"
CERTIFY_FORMAT = "hovercraft-certify/1"
#: the folder of the exported certificates, one subfolder per cell and level
CERTIFICATES = "certificates"
#: what a run writes besides study.toml and meta.json (an earlier run's are removed first)
CERTIFY_OUTPUTS = ("certify.json", "failing_cells.csv", CERTIFICATES, "certify.png")
#: the columns of failing_cells.csv: the study cell, the level, the grid cell's index i0..i3, its
#: failing leaves, the worst leaf's command and map, the image's width and the set's room about its
#: centre per coordinate (4 significant digits; the cell's box is the grid's, in certify.json), the
#: simulated tries and exits
FAILING_COLUMNS = (
    "cell",
    "level",
    "chart",
    *(f"i{a}" for a in range(4)),
    "leaves",
    "command",
    "flow",
    *(f"width_{a}" for a in range(4)),
    *(f"margin_{a}" for a in range(4)),
    "tries",
    "exits",
)


def certificate_folder(index: int, level: float) -> str:
    """The folder (relative to the run folder) of cell ``index``'s certificate at ``level``."""
    return f"{CERTIFICATES}/cell{index}-level{level:g}"


def _finite(x: float) -> float | None:
    """``x`` as a JSON number, None where it is not finite (NaN: not run or not certified)."""
    return float(x) if math.isfinite(x) else None


def found_lower(cert: CellCertificate, level: LevelResult) -> float:
    """The largest simulated ``||e||`` [m] at ``level``: its random Monte Carlo maximum and, at the
    study's own level (the first run), the per-sample adversary's worst; NaN when neither ran."""
    found = [level.found_random]
    if level is cert.levels[0]:
        found.append(cert.found_adversary)
    finite = [f for f in found if math.isfinite(f)]
    return max(finite) if finite else float("nan")


def quoted_interval(cert: CellCertificate) -> str | None:
    """``sup ||e|| in [found, U] m`` at the largest level that closes (None: none closes)."""
    ok = [r for r in cert.levels if r.certified]
    if not ok:
        return None
    best = max(ok, key=lambda r: r.level)
    return interval_text(found_lower(cert, best), best.result.U)


def _level_entry(cert: CellCertificate, level: LevelResult) -> dict[str, Any]:
    r = level.result
    where = certificate_folder(cert.index, level.level)
    return {
        "level": float(level.level),
        "certified": bool(r.certified),
        "U": _finite(r.U),
        "reason": r.reason,
        "chart": r.chart.name,
        "grid": {"lo": list(r.grid.lo), "step": list(r.grid.step), "shape": list(r.grid.shape)},
        "start_cells": int(r.start_cells),
        "final_cells": int(np.count_nonzero(r.occupied)),
        "rounds": int(r.rounds),
        "added": int(r.added),
        "leaves": int(r.leaves),
        "failing_cells": len(r.failing),
        "failing_exits": sum(1 for f in r.failing if f.exits > 0),
        "wall_s": float(r.wall_s),
        "found_random": _finite(level.found_random),
        "simulated_s_bound": _finite(level.simulated_s_bound),
        "certificate": {"json": f"{where}/certificate.json", "npz": f"{where}/certificate.npz"},
    }


def certify_fields(study: Study, options: CertifyOptions) -> dict[str, Any]:
    """The run's own fields of ``meta.json``: the study file, its seed and the options."""
    return {"study": study.path, "seed": study.settings.seed, "options": options}


def certify_folder(out: str | Path) -> RunFolder:
    """The run folder ``out`` of a certify run (check it with :meth:`RunFolder.check` before any work)."""
    return RunFolder(out, CERTIFY_KIND)


@contextmanager
def open_certify(
    folder: RunFolder, study: Study, options: CertifyOptions, *, command: Sequence[str]
) -> Iterator[RunFolder]:
    """Hold ``folder`` for a run: ``meta.json`` (``command``, the study's input files, the study, its
    seed and ``options``), an earlier run's outputs removed, the resolved ``study.toml`` written."""
    with folder.open(
        command=command, inputs=input_files(study), clear=CERTIFY_OUTPUTS, **certify_fields(study, options)
    ) as run:
        run.write_study(study)
        yield run


def certify_document(study: Study, certificates: Sequence[CellCertificate]) -> dict[str, Any]:
    """The content of ``certify.json`` (module docstring): ``format``, ``study``, ``seed`` and per
    cell ``index``, ``label``, ``levels`` (each level's entry), ``found_adversary`` [m] (None: not
    run), ``closes`` (the largest certified level, None: none), ``interval`` (None: none closes),
    ``wall_s``."""
    cells = []
    for cert in certificates:
        cells.append(
            {
                "index": int(cert.index),
                "label": cert.label,
                "levels": [_level_entry(cert, lv) for lv in cert.levels],
                "found_adversary": _finite(cert.found_adversary),
                "closes": cert.closes,
                "interval": quoted_interval(cert),
                "wall_s": float(cert.wall_s),
            }
        )
    return {"format": CERTIFY_FORMAT, "study": study.path, "seed": study.settings.seed, "cells": cells}


def _digits(x: float) -> str:
    """A width or margin to 4 significant digits: the table lists tens of thousands of cells."""
    return f"{x:.4g}"


def failing_rows(certificates: Sequence[CellCertificate]) -> list[list[Any]]:
    """The rows of ``failing_cells.csv`` (:data:`FAILING_COLUMNS`), per cell, level and failing cell."""
    rows = []
    for cert in certificates:
        for lv in cert.levels:
            for f in lv.result.failing:
                rows.append(
                    [cert.index, float(lv.level), lv.result.chart.name, *f.cell, f.leaves, f.command, f.flow]
                    + [_digits(x) for x in (*f.width, *f.margin)]
                    + [f.tries, f.exits]
                )
    return rows


def save_certify(folder: RunFolder, study: Study, certificates: Sequence[CellCertificate]) -> list[Path]:
    """Write ``certify.json``, ``failing_cells.csv`` and every level's certificate (``.json`` and
    ``.npz``) into the open ``folder``; returns their paths (the certificates' last)."""
    paths = [
        folder.write_json("certify.json", certify_document(study, certificates)),
        folder.write_csv("failing_cells.csv", FAILING_COLUMNS, failing_rows(certificates)),
    ]
    for cert in certificates:
        for lv in cert.levels:
            where = certificate_folder(cert.index, lv.level)
            paths.append(folder.write_json(f"{where}/certificate.json", certificate_document(lv)))
            paths.append(folder.write_npz(f"{where}/certificate.npz", certificate_arrays(lv)))
    return paths


def read_certify(out: str | Path) -> dict[str, Any]:
    """The content of ``out/certify.json`` as :func:`certify_document` writes it; a folder that is no
    certify run folder, or a missing or unreadable file, raises ``ValueError`` in one line."""
    run = load_run(out)
    if run.kind != CERTIFY_KIND:
        raise RunFolderError(f"{out}: a {run.kind} run folder; allowed is the --out folder of hovercraft-mc certify")
    return run.json("certify.json")
