"""``hovercraft-mc check-theorem6``: test the claims of Theorem 6 (MODEL.md §6)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from ..analyses.theorem6 import CLAIMS, check_theorem6
from ..analyses.theorem6.data import load_sub_studies
from ..study.build import check_references
from ..study.estimate import combine, extrapolate, probe
from .common import (
    StopOnSignal,
    UsageError,
    add_dry_run,
    add_output_options,
    check_output_dir,
    enable_x64,
    estimate_lines,
    positive_count,
)

ORDER = 40


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "check-theorem6",
        help="run the Theorem 6 sweeps and write a report with verdicts",
        description="Run the studies of studies/theorem6/ and write DIR/theorem6.md (report with figures), "
        "DIR/theorem6.json and DIR/theorem6_*.png: one verdict (supported, violated, inconclusive) per claim "
        "of MODEL.md §6, each computed by a stated rule. Sub-sweeps go to DIR/sweeps/NAME (cells/ removed).",
    )
    add_output_options(p, quick="small sweeps (the studies' [quick] tables), < 3 min", figures=False)
    p.add_argument("--vehicles", type=int, default=None, metavar="N", help="vehicles per cell in every sub-study")
    p.add_argument(
        "--reuse",
        action="store_true",
        help="keep finished sub-sweeps in DIR/sweeps whose study.toml matches (implies --force)",
    )
    p.add_argument(
        "--worst-case",
        type=Path,
        default=None,
        metavar="DIR",
        help="a worst-case run folder (hovercraft-mc worst-case) for the report's section on the bound's supremum",
    )
    p.add_argument(
        "--tail",
        type=Path,
        default=None,
        metavar="DIR",
        help="a tail run folder (hovercraft-mc tail) for the same section (needs --worst-case)",
    )
    add_dry_run(p)
    p.set_defaults(run=run)


def _estimate_lines(quick: bool, vehicles: int | None) -> list[str]:
    """The estimate of the sub-sweeps: one probe of the largest sub-study, its rates for all."""
    studies = load_sub_studies(quick=quick, vehicles=vehicles)
    for study in studies.values():
        check_references(study)
    work = {n: len(st.cells()) * st.settings.vehicles * st.settings.duration for n, st in studies.items()}
    biggest = max(work, key=work.__getitem__)
    rates = probe(studies[biggest])
    est = combine([extrapolate(st, rates) for st in studies.values()])
    return estimate_lines(est, what=f"{len(studies)} sub-studies: ")


def _check_section_folders(worstcase: Path | None, tail: Path | None) -> None:
    """Refuse a --worst-case / --tail folder without its table, and --tail alone (exit 2)."""
    if tail is not None and worstcase is None:
        raise UsageError(f"--tail = {tail}: allowed only with --worst-case DIR (the section compares the two)")
    for option, folder, table in (("--worst-case", worstcase, "worstcase.csv"), ("--tail", tail, "tail.csv")):
        if folder is not None and not (folder / table).is_file():
            raise UsageError(f"{option} = {folder}: allowed is a run folder with {table} (none there)")


def run(args: argparse.Namespace) -> int:
    positive_count("vehicles", args.vehicles)
    _check_section_folders(args.worst_case, args.tail)
    out: Path = args.out
    check_output_dir(out, force=args.force or args.reuse, keep=(".gitignore",))
    enable_x64(args.x64)
    lines = "\n".join(_estimate_lines(args.quick, args.vehicles))
    if args.dry_run:
        print(f"{lines}\ndry run: nothing written to {out}")
        return 0
    print(lines, file=sys.stderr, flush=True)
    from ..figures import common, theorem6  # the one lazy import: matplotlib is slow to load

    common.use_agg()

    t0 = time.perf_counter()
    with StopOnSignal("stopping (finished sub-sweeps are kept; rerun with --reuse) ...", interrupt=True):
        report = check_theorem6(
            out,
            quick=args.quick,
            vehicles=args.vehicles,
            log=lambda m: print(m, file=sys.stderr, flush=True),
            reuse=args.reuse,
            worstcase=args.worst_case,
            tail=args.tail,
        )
        theorem6.theorem6_figures(report.plot, out, {c.number: c.figure for c in CLAIMS})
    for r in report.results:
        print(f"claim {r.claim.number} ({r.claim.title}): {r.verdict.verdict} -- {r.outcome.key}")
    print(f"wrote {out / 'theorem6.md'} and {out / 'theorem6.json'} in {time.perf_counter() - t0:.1f} s")
    return 0
