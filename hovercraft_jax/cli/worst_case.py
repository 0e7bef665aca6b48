"""``hovercraft-mc worst-case``: search the admissible disturbance that maximises a
cell's ultimate error and compare it with the cell's random Monte Carlo."""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
import time
from pathlib import Path
from typing import Any

from .common import UsageError, add_output_options, check_output_dir, enable_x64

ORDER = 70

#: the [worstcase] table of a study file: key -> (default, check, allowed text)
WORSTCASE_KEYS: dict[str, tuple[Any, Any, str]] = {
    "population": (128, lambda v: _int(v) and v >= 2, "an integer >= 2"),
    "generations": (25, lambda v: _int(v) and v >= 1, "an integer >= 1"),
    "pieces": (16, lambda v: _int(v) and v >= 1, "an integer >= 1"),
    "sinusoids": (2, lambda v: _int(v) and v >= 0, "an integer >= 0"),
    "f_min": (0.0, lambda v: _num(v) and v >= 0, "a number >= 0 [Hz]"),
    "f_max": (0.5, lambda v: _num(v) and v >= 0, "a number >= 0 [Hz]"),
    "bound": ("disk", lambda v: v in ("box", "disk"), "'box' (|delta_i| <= level_i) or 'disk' (planar norm)"),
    "elite_frac": (0.1, lambda v: _num(v) and 0 < v < 1, "a number in (0, 1)"),
    "sigma0": (1.0, lambda v: _num(v) and v > 0, "a number > 0"),
    "search_seed": (0, lambda v: _int(v) and v >= 0, "an integer >= 0"),
    "vehicle": (0, lambda v: _int(v) and v >= 0, "an integer >= 0 (whose draws are fixed)"),
    "cells": (None, lambda v: isinstance(v, list) and all(_int(i) and i >= 0 for i in v), "a list of cell indices"),
    "random_fixed": (1000, lambda v: _int(v) and v >= 0, "an integer >= 0 (random constant draws, fixed noise)"),
    "seeded": (True, lambda v: isinstance(v, bool), "true (generation 0 = the random constant draws) or false"),
}


def _int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "worst-case",
        help="search the worst admissible disturbance of a study's cells (CEM)",
        description="For each cell of a study, search the admissible disturbance (parametric: K pieces, a "
        "constant and M sinusoids per component, |delta_i(t)| <= level_i) that maximises the ultimate error, "
        "with one vehicle's plant, initial state and noise fixed, by the cross-entropy method; compare with "
        "the cell's random Monte Carlo. Search options come from the study's [worstcase] table (keys: "
        + ", ".join(WORSTCASE_KEYS)
        + "); the options below override it. Writes DIR/worstcase.csv, "
        "DIR/history.csv, DIR/worst_cellNNN.npz, DIR/study.toml, DIR/meta.json and figures.",
    )
    p.add_argument("study", type=Path, metavar="STUDY.toml", help="study file (studies/README.md)")
    p.add_argument("--population", type=int, default=None, help="population per generation")
    p.add_argument("--generations", type=int, default=None, help="generations")
    p.add_argument("--pieces", type=int, default=None, help="piecewise-constant intervals K")
    p.add_argument("--sinusoids", type=int, default=None, help="sinusoids M per component")
    p.add_argument("--bound", choices=("box", "disk"), default=None, help="admissible set of the planar part")
    p.add_argument("--cells", type=str, default=None, metavar="I,J,...", help="cell indices (default: all)")
    p.add_argument("--vehicles", type=int, default=None, metavar="N", help="vehicles of the random Monte Carlo")
    p.add_argument("--seed", type=int, default=None, help="study seed (overrides the study)")
    add_output_options(p, quick="apply the study's [quick] and [worstcase.quick] tables")
    p.set_defaults(run=run)


def read_worstcase_study(
    path: Path, *, quick: bool = False, overrides: dict[str, Any] | None = None
) -> tuple[Any, dict[str, Any]]:
    """Parse a study file whose optional ``[worstcase]`` table (with an optional
    ``quick`` sub-table) holds the search options; returns (Study, options)."""
    from ..study.parse import StudyError, parse_study, read_toml

    data = read_toml(path)
    table = data.pop("worstcase", {})
    if not isinstance(table, dict):
        raise StudyError(f"{path}: worstcase = {table!r}: allowed is a table ([worstcase])")
    quick_table = table.pop("quick", {})
    if not isinstance(quick_table, dict):
        raise StudyError(f"{path}: worstcase.quick: allowed is a table")
    opts = {k: v[0] for k, v in WORSTCASE_KEYS.items()}
    for name, layer in (("worstcase", table), ("worstcase.quick", quick_table)):
        for k, v in layer.items():
            if k not in WORSTCASE_KEYS:
                raise StudyError(f"{path}: {name}.{k} = {v!r}: unknown key; allowed keys: {', '.join(WORSTCASE_KEYS)}")
            if not WORSTCASE_KEYS[k][1](v):
                raise StudyError(f"{path}: {name}.{k} = {v!r}: allowed is {WORSTCASE_KEYS[k][2]}")
            if name == "worstcase" or quick:
                opts[k] = v
    study = parse_study(data, str(path), quick=quick, overrides=overrides)
    return study, opts


def _csv(rows: list[dict[str, Any]]) -> str:
    buf = io.StringIO()
    if rows:
        w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
        w.writeheader()
        for r in rows:
            w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in r.items()})
    return buf.getvalue()


def run(args: argparse.Namespace) -> int:
    enable_x64(args.x64)
    out: Path = args.out
    check_output_dir(out, force=args.force)
    overrides = {"vehicles": args.vehicles, "seed": args.seed}
    study, opts = read_worstcase_study(args.study, quick=args.quick, overrides=overrides)
    for name in ("population", "generations", "pieces", "sinusoids", "bound"):
        v = getattr(args, name)
        if v is not None:
            if not WORSTCASE_KEYS[name][1](v):
                raise UsageError(f"--{name} = {v!r}: allowed is {WORSTCASE_KEYS[name][2]}")
            opts[name] = v
    if args.cells is not None:
        try:
            opts["cells"] = [int(c) for c in args.cells.split(",")]
        except ValueError:
            raise UsageError(f"--cells = {args.cells!r}: allowed is comma-separated cell indices") from None
    if opts["f_max"] < opts["f_min"]:
        raise UsageError(f"worstcase.f_max = {opts['f_max']!r}: allowed is a number >= f_min = {opts['f_min']!r}")
    cells = study.cells()
    chosen = list(range(len(cells))) if opts["cells"] is None else list(opts["cells"])
    bad = [i for i in chosen if not 0 <= i < len(cells)]
    if bad:
        raise UsageError(f"cells = {bad}: allowed is cell indices < {len(cells)}")
    if opts["vehicle"] >= max(1, study.settings.vehicles):
        raise UsageError(
            f"worstcase.vehicle = {opts['vehicle']}: allowed is < study.vehicles = {study.settings.vehicles}"
        )
    from ..study.build import check_references

    check_references(study)

    from ..analyses.worstcase.search import run_worst_case
    from ..study.parse import to_toml
    from ..util.io import atomic_write_text

    out.mkdir(parents=True, exist_ok=True)
    resolved = (
        to_toml(study)
        + "\n[worstcase]\n"
        + "".join(f"{k} = {json.dumps(v)}\n" for k, v in opts.items() if v is not None)
    )
    atomic_write_text(out / "study.toml", resolved)
    t0 = time.perf_counter()
    rows, history, written = run_worst_case(
        study, opts, chosen, out, figures=not args.no_figures, log=lambda s: print(s, flush=True)
    )
    atomic_write_text(out / "worstcase.csv", _csv(rows))
    atomic_write_text(out / "history.csv", _csv(history))
    from ..util.provenance import environment

    meta = {
        **environment(),
        "seed": study.settings.seed,
        "wall_s": time.perf_counter() - t0,
        "options": opts,
        "cells": chosen,
    }
    atomic_write_text(out / "meta.json", json.dumps(meta, indent=2) + "\n")
    for r in rows:
        print(
            f"cell {r['cell']}: worst found {r['worst_found']:.4f} m, random MC max {r['mc_max']:.4f} m "
            f"(ratio {r['ratio_mc_max']:.3f}), fixed-noise random max {r['fixed_random_max']:.4f} m"
        )
    for w in [out / "worstcase.csv", out / "history.csv", *written]:
        print(f"wrote {w}")
    return 0
