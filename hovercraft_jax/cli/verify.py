"""``hovercraft-mc verify``: re-run a sample of a sweep's cells and compare bit for bit."""

from __future__ import annotations

import argparse
from pathlib import Path

from .common import UsageError, enable_x64

ORDER = 50
#: the command name and its line in ``hovercraft-mc --help`` (read without importing this module)
COMMAND = "verify"
HELP = "re-run a sample of a sweep's cells and check summary.csv matches exactly"


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        COMMAND,
        help=HELP,
        description="Re-run K finished cells of the sweep in DIR (spread evenly, first and last included) from "
        "DIR/study.toml at the precision and chunk size in DIR/meta.json, and check that their summary.csv "
        "rows and cells/NNNNN.npz arrays match the stored ones exactly; check every cell file against its "
        "SHA-256 in cells/index.json. Exit 0 if all match, 1 on a mismatch or a damaged cell file, 2 if DIR "
        "cannot be verified.",
    )
    p.add_argument("out", type=Path, metavar="DIR", help="output folder of a sweep")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--cells", type=int, default=None, metavar="K", help="how many cells to re-run (default 2)")
    g.add_argument("--all", action="store_true", help="re-run every finished cell")
    p.add_argument(
        "--chunk",
        type=int,
        default=None,
        metavar="C",
        help="vehicles per chunk (default: the run's; the results do not depend on it)",
    )
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    if args.cells is None:
        args.cells = 2
    if not args.all and args.cells < 1:
        raise UsageError(f"--cells = {args.cells}: allowed is an integer >= 1 (or --all)")
    if args.chunk is not None and args.chunk < 1:
        raise UsageError(f"--chunk = {args.chunk}: allowed is an integer >= 1")
    from .. import study  # the one lazy import: the study layer loads JAX

    meta = study.read_meta(args.out)  # before any JAX array: it decides the precision
    enable_x64(meta["x64"])

    def progress(c: study.CellCheck) -> None:
        if c.ok:
            extra = "" if c.array_mismatches is None else ", cell file arrays identical"
            print(f"{c.label}: OK, every summary.csv column identical{extra} ({c.wall_s:.1f} s)")
            return
        print(f"{c.label}: MISMATCH")
        for col, stored, fresh in c.mismatches:
            print(f"  {col}: stored {stored}, recomputed {fresh}")
        if c.array_mismatches:
            print(f"  cells/{c.cell:05d}.npz arrays differ: {', '.join(c.array_mismatches)}")

    rep = study.verify_output(args.out, cells=None if args.all else args.cells, chunk=args.chunk, progress=progress)
    for line in rep.damaged:
        print(f"DAMAGED {line}")
    bad = [c for c in rep.checks if not c.ok]
    prec = "float64" if rep.x64 else "float32"
    print(
        f"verify {args.out}: {len(rep.checks) - len(bad)}/{len(rep.checks)} re-run cells match exactly "
        f"({rep.cells_stored}/{rep.cells_total} cells stored, {prec}, chunk {rep.chunk})"
        + ("" if not bad else f"; MISMATCH in cell(s) {', '.join(str(c.cell) for c in bad)}")
        + ("" if not rep.damaged else f"; {len(rep.damaged)} damaged cell file(s) (sweep --resume recomputes them)")
    )
    if bad:

        def code(c: tuple[str | None, bool | None]) -> str:
            dirty = {True: " + uncommitted changes", False: "", None: " (uncommitted changes unknown)"}[c[1]]
            return f"{(c[0] or 'unknown')[:10]}{dirty}"

        print(
            f"note: {args.out} was written by commit {code(rep.stored_code)}; this is commit "
            f"{code(rep.current_code)}. Results are bit-reproducible only for the same code, precision and "
            "platform; a code change that reorders floating-point operations shows up here."
        )
    return 1 if bad or rep.damaged else 0
