"""``hovercraft-mc certify``: a certified ultimate bound ``sup ||e|| <= U`` on a study's reduced
cells (a circle at constant speed with ``lambda = beta``), by a forward-invariant set of grid cells
of the 4-D rotating sliding coordinates checked in interval arithmetic over one sampling period."""

from __future__ import annotations

import argparse
import difflib
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .common import StopOnSignal, UsageError, add_output_options, enable_x64, eprint, figure_module

ORDER = 45
#: the command name and its line in ``hovercraft-mc --help`` (read without importing this module)
COMMAND = "certify"
HELP = "a certified ultimate bound sup ||e|| <= U on reduced cells (circle, lambda = beta) by forward invariance"

#: the charts and disturbance sets the check supports (``analyses.certify.charts.CHARTS``, ``ReducedCell.bound``)
CHARTS = ("state", "law")
BOUNDS = ("box", "disk")
#: the small budget of --quick (the study's [quick] table besides): options given explicitly win
QUICK = {
    "cells": (10, 10, 10, 10),
    "trajectories": 40,
    "steps": 150,
    "keep_from": 50,
    "depth": 2,
    "screen_depth": 1,
    "leaf_tries": 16,
    "rounds": 1,
    "tries": 50,
    "adversary": False,
    "vehicles": 32,
}
#: the largest bisection depth accepted (a cell is checked as up to 2 ** depth leaves)
MAX_DEPTH = 20


def _levels(text: str) -> tuple[float, ...]:
    try:
        values = [float(x) for x in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers > 0, got {text!r}") from None
    if not values or not all(math.isfinite(v) and v > 0 for v in values):
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers > 0, got {text!r}")
    return tuple(sorted(set(values), reverse=True))


def _grid_cells(text: str) -> tuple[int, ...]:
    try:
        values = tuple(int(x) for x in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 4 or min(values) < 2:
        raise argparse.ArgumentTypeError(f"expected four integers >= 2 (cells per coordinate), got {text!r}")
    return values


def _choice(allowed: tuple[str, ...]) -> Callable[[str], str]:
    """An argparse type accepting one of ``allowed``, with a did-you-mean for a near miss."""

    def check(text: str) -> str:
        if text in allowed:
            return text
        close = difflib.get_close_matches(text, allowed, n=1, cutoff=0.6)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise argparse.ArgumentTypeError(f"{text!r}: allowed is one of {', '.join(allowed)}{hint}")

    return check


def _at_least(low: int) -> Callable[[str], int]:
    def check(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer >= {low}, got {text!r}") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"expected an integer >= {low}, got {text!r}")
        return value

    return check


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        COMMAND,
        help=HELP,
        description="For each cell of a study that is a reduced cell (a circle at constant speed, the paper's law "
        "on the measured state, nominal vehicle, ideal fans, no spread, lambda = beta = b_lin / m), build a union "
        "of grid cells of the 4-D rotating sliding coordinates (sigma_x, sigma_y, psi, omega) from simulated states "
        "and check in float64 interval arithmetic that it is forward invariant over one sampling period (every "
        "command the law may give, the exact flow under any disturbance within its bound and the project's RK4 "
        "map); then U = sup ||s|| / lambda over the set bounds the ultimate ||e||. The study's own noise and "
        "disturbance level is tried first; if it does not close, each --levels value below it, until one closes. "
        "Beside U: the random Monte Carlo maximum of ||e|| (the study's vehicles) and the per-sample adversary's "
        "worst. Writes DIR/certify.json, DIR/failing_cells.csv, DIR/certificates/cell<I>-level<L>/certificate.json "
        "and .npz (python -m tests.analyses.certify_recheck re-checks them), DIR/certify.png, DIR/study.toml, "
        "DIR/meta.json (docs/how-to/certify.md).",
    )
    p.add_argument("study", type=Path, metavar="STUDY.toml", help="study file (studies/certify.toml)")
    p.add_argument(
        "--levels",
        type=_levels,
        default=None,
        metavar="L1,L2,...",
        help="fallback levels below the study's own (noise and disturbance scaled so their largest component is "
        "the level), tried largest first up to the first that closes (default 0.025,0.01)",
    )
    p.add_argument(
        "--cells",
        type=_grid_cells,
        default=None,
        metavar="N1,N2,N3,N4",
        help="grid cells per coordinate, four integers >= 2 (default 24,24,24,24)",
    )
    p.add_argument(
        "--chart",
        type=_choice(CHARTS),
        default="state",
        metavar="{state,law}",
        help="the grid's coordinates: state (sigma_x, sigma_y, psi, omega) or law (s1, s2, theta_err, omega) "
        "(default state)",
    )
    p.add_argument(
        "--depth",
        type=_at_least(0),
        default=None,
        metavar="D",
        help=f"bisections of a cell before it counts as failing, 0 .. {MAX_DEPTH} (default 8)",
    )
    p.add_argument(
        "--tries",
        type=_at_least(1),
        default=None,
        metavar="N",
        help="simulated one-step tries from each failing cell at the end (default 10000)",
    )
    p.add_argument(
        "--rounds", type=_at_least(0), default=None, metavar="R", help="enlargement rounds at most (default 40)"
    )
    p.add_argument(
        "--bound",
        type=_choice(BOUNDS),
        default="box",
        metavar="{box,disk}",
        help="the disturbance set: box (|delta_i| <= level, Theorem 6's) or disk (the planar part in a disk, the "
        "Monte Carlo draws') (default box)",
    )
    p.add_argument("--no-adversary", action="store_true", help="skip the per-sample adversary's worst")
    p.add_argument(
        "--vehicles",
        type=_at_least(1),
        default=None,
        metavar="N",
        help="Monte Carlo vehicles for the random maximum (default: the study's)",
    )
    p.add_argument("--seed", type=int, default=None, help="study seed (overrides the study)")
    add_output_options(
        p,
        quick="a small budget for the tests and trying it out: the study's [quick] table, grid 10^4, "
        "2 x 40 trajectories x 150 steps (states from step 50), depth 2 (screening 1), 16 tries per failing leaf, "
        "1 round, 50 verdict tries, 32 Monte Carlo vehicles, no adversary (options given explicitly win); a "
        "certificate found so is as sound as any, but at this budget the check seldom closes",
    )
    p.add_argument(
        "--dry-run",
        action="store_true",
        help="validate, then print per cell its reduced cell (or why it is none), the levels and the budget; "
        "writes nothing",
    )
    p.set_defaults(run=run)


def _option_values(args: argparse.Namespace) -> dict[str, Any]:
    """The options asked for (--quick's where not given), validated; keyword arguments of
    ``CertifyOptions`` and ``CheckSettings`` (``check``), or the defaults there where absent."""
    quick = QUICK if args.quick else {}

    def pick(name: str) -> Any:
        given = getattr(args, name, None)
        return given if given is not None else quick.get(name)

    if args.depth is not None and args.depth > MAX_DEPTH:
        raise UsageError(f"--depth = {args.depth}: allowed is an integer 0 .. {MAX_DEPTH}")
    check = {"depth": pick("depth"), "rounds": pick("rounds"), "verdict_tries": pick("tries")}
    if args.quick:
        check.update(screen_depth=QUICK["screen_depth"], tries=QUICK["leaf_tries"])
    if check["depth"] is not None:
        check["screen_depth"] = min(check.get("screen_depth", 2), check["depth"])
    values = {
        "levels": args.levels,
        "cells": pick("cells"),
        "chart": args.chart,
        "bound": args.bound,
        "mc_vehicles": pick("vehicles"),
        "adversary": not args.no_adversary and quick.get("adversary", True),
    }
    for name in ("trajectories", "steps", "keep_from"):
        values[name] = quick.get(name)
    return {
        "check": {k: v for k, v in check.items() if v is not None},
        **{k: v for k, v in values.items() if v is not None},
    }


def _cell_levels(rc: Any, levels: tuple[float, ...]) -> list[float]:
    """The levels a cell's gate runs, at most: its own, then each fallback below it."""
    own = max(max(rc.noise), max(rc.disturbance))
    return [own, *[x for x in levels if x < own]]


def _plan_lines(args: argparse.Namespace, study: Any, plan: Any) -> list[str]:
    """The dry run's text: the budget, then per cell its reduced cell and levels (or why it has none)."""
    o, c = plan.options, plan.options.check
    n = len(plan.cells)
    vehicles = o.mc_vehicles or study.settings.vehicles
    lines = [
        f"{args.study}: {n} cell{'s' * (n != 1)}; grid {'x'.join(map(str, o.cells))} ({o.chart} chart, pad {o.pad:g}, "
        f"dilation {o.dilation}); candidate from 2 x {o.trajectories} trajectories x {o.steps} steps (states from "
        f"step {o.keep_from}); check to depth {c.depth} (screening {c.screen_depth}), {c.tries} tries per failing "
        f"leaf, at most {c.rounds} rounds, {c.verdict_tries} verdict tries per failing cell; {o.bound} disturbance "
        f"set; random maximum from {vehicles} Monte Carlo vehicles; adversary {'on' if o.adversary else 'off'}"
    ]
    for _i, label, rc, reason in plan.cells:
        if rc is None:
            lines.append(f"{label}: not a reduced cell: {reason}")
            continue
        levels = ", ".join(f"{x:g}" for x in _cell_levels(rc, o.levels))
        lines.append(
            f"{label}: reduced cell R = {rc.radius:g} m, v = {rc.speed:g} m/s, lambda = beta = "
            f"{rc.beta:.6g} 1/s, Ts = {rc.Ts:g} s, noise {max(rc.noise):g}, disturbance {max(rc.disturbance):g}; "
            f"levels {levels} (up to the first that closes)"
        )
    return lines


def _refuse_unsupported(args: argparse.Namespace, plan: Any) -> None:
    for i, _label, rc, reason in plan.cells:
        if rc is None:
            raise UsageError(f"{args.study}: cell {i}: {reason}")


def _report(certificates: list[Any], quoted: Callable[[Any], str | None]) -> None:
    """Print each cell's levels, the adversary's worst and what closes."""
    for cert in certificates:
        for lv in cert.levels:
            r = lv.result
            verdict = f"certified, U = {r.U:.4g} m" if r.certified else f"not certified ({r.reason})"
            exits = sum(1 for f in r.failing if f.exits > 0)
            print(
                f"{cert.label} level {lv.level:g}: {verdict}; set {int(r.occupied.sum())} cells "
                f"(candidate {r.start_cells}, +{r.added} in {r.rounds} round(s)), {len(r.failing)} failing "
                f"({exits} with simulated exits); random max {lv.found_random:.4g} m, simulated ||s||/lambda "
                f"{lv.simulated_s_bound:.4g} m; {r.wall_s:.1f} s"
            )
        adv = cert.found_adversary
        adv_text = f"{adv:.4g} m at level {cert.levels[0].level:g}" if math.isfinite(adv) else "not run"
        interval = quoted(cert)
        closes = (
            f"closes at level {cert.closes:g}: {interval}"
            if interval
            else "no level closes: not certified (failing_cells.csv lists what fails)"
        )
        print(f"{cert.label}: adversary's worst {adv_text}; {closes}")


def run(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    values = _option_values(args)  # validated before JAX loads
    enable_x64(args.x64)
    from ..analyses import certify, study_file  # lazy: the analysis layer loads JAX
    from ..study import check_references

    study = study_file.load_study_file(args.study, quick=args.quick, overrides={"seed": args.seed})
    options = certify.CertifyOptions(
        **{k: v for k, v in values.items() if k != "check"}, check=certify.CheckSettings(**values["check"])
    )
    plan = certify.certify_plan(study, options)
    if args.dry_run:
        print("\n".join(_plan_lines(args, study, plan)), flush=True)
    _refuse_unsupported(args, plan)
    folder = certify.certify_folder(args.out)
    folder.check(force=args.force)
    if args.dry_run:
        print(f"dry run: nothing written to {args.out}")
        return 0
    check_references(study)
    chosen = [i for i, _, _, _ in plan.cells]
    with certify.open_certify(folder, study, options, command=args.command_line) as run_folder:
        certificates = []
        with StopOnSignal("stopping: the run folder stays incomplete", interrupt=True):
            for k, i in enumerate(chosen):

                def say(text: str, where: str = f"cell {i} ({k + 1}/{len(chosen)})") -> None:
                    eprint(f"[{time.perf_counter() - t0:7.1f} s] {where}: {text}", flush=True)

                certificates.append(certify.certify_cell(study, i, options, progress=say))
        written = certify.save_certify(run_folder, study, certificates)
        figures = []
        if not args.no_figures:
            title = f"{study.settings.name}: certified ultimate bound ({options.chart} chart)"
            path = run_folder.figure_path("certify.png")
            figures.append(figure_module("certify").certify_figure(certificates, path, title=title))
        run_folder.finish(figures=figures, wall_s=time.perf_counter() - t0)
    _report(certificates, certify.quoted_interval)
    for w in [*written, *figures, run_folder.file("meta.json")]:
        print(f"wrote {w}")
    sys.stdout.flush()
    return 0
