"""``hovercraft-mc replay``: is a real run typical of the model?  A flight log against the
simulated runs of a study cell started at the log's first state."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..analyses.replay import (
    AXIS_NAMES,
    MIN_INSIDE,
    SWITCH_WINDOW,
    TYPICAL_RANGE,
    Replay,
    ReplayOptions,
    plan_replay,
    replay,
    replay_inputs,
    save_replay,
)
from ..analyses.study_file import load_study_file
from ..study.build import check_references
from ..study.flightlog import read_log
from ..study.run_folder import RunFolder
from .common import (
    StopOnSignal,
    UsageError,
    add_output_options,
    enable_x64,
    eprint,
    figure_module,
    nonneg_float,
)

ORDER = 80
#: the command name and its line in ``hovercraft-mc --help`` (read without importing this module)
COMMAND = "replay"
HELP = "replay a flight log against a study cell's simulated runs: is the real run typical?"


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        COMMAND,
        help=HELP,
        description="Simulate N vehicles of a study cell (its plant and gain spreads, noise and disturbance "
        "draws, as the Monte Carlo draws them) from the logged start state of LOG.csv (columns "
        "t,x,y,theta,cs,cp) and place the log among them: its position error ||p_log(t) - p_r(t + offset)|| "
        "against the simulated 5/25/50/75/95 % bands per sample, its fan switching rate against theirs, and "
        "the percentiles of its mean error and switching rate after the transient. Verdict: typical iff both "
        f"percentiles lie in [{TYPICAL_RANGE[0]:g}, {TYPICAL_RANGE[1]:g}] and at least {MIN_INSIDE:.0%} of its "
        "judged samples lie in the 5-95 % band. The log is judged under each assumption it cannot tell apart "
        "(velocity estimate state/fd, fan lag off/the cell's tau, disturbance zero/the cell's), the band "
        "Bonferroni-corrected for their number, and the verdict says which the log contradicts. Writes "
        "DIR/replay.json, DIR/replay.csv, DIR/replay_error.png, DIR/replay_switching.png.",
    )
    p.add_argument("log", type=Path, metavar="LOG.csv", help="flight log (t,x,y,theta,cs,cp; see README)")
    p.add_argument("--study", type=Path, required=True, metavar="STUDY.toml", help="study whose model is the reference")
    p.add_argument("--cell", type=int, default=0, metavar="I", help="the study's cell (sweep order; default 0)")
    p.add_argument(
        "--segment",
        type=int,
        default=0,
        metavar="I",
        help="the log segment to replay (a log splits at dropped frames; default 0, the first)",
    )
    p.add_argument(
        "--offset",
        type=float,
        default=0.0,
        metavar="T",
        help="reference time [s] of the log's first row (default 0: the log starts at the reference's t = 0)",
    )
    p.add_argument("--vehicles", type=int, default=None, metavar="N", help="simulated runs (default: the study's)")
    p.add_argument(
        "--transient",
        type=nonneg_float,
        default=None,
        metavar="T",
        help="seconds after the replayed row before the judged window (default: the study's transient, "
        "at most half the replayed stretch)",
    )
    p.add_argument(
        "--chunk", type=int, default=None, metavar="C", help="vehicles per compiled batch (default: study's)"
    )
    p.add_argument(
        "--vary",
        default=",".join(AXIS_NAMES),
        metavar="AXES",
        help="the assumptions to judge the log under both ways, a comma-separated subset of "
        f"{','.join(AXIS_NAMES)} (velocity: run.velocity state and fd; lag: actuator.tau 0 and the cell's; "
        "disturbance: none and the cell's), or 'none' for the study's own alone; the band is Bonferroni-"
        "corrected for the number of variants (default: all three)",
    )
    add_output_options(p, quick="use the study's [quick] table (its vehicles and chunk)")
    p.set_defaults(run=run)


def _axes(text: str) -> tuple[str, ...]:
    """``--vary``: ``velocity,lag`` -> ``("velocity", "lag")``; ``none`` -> ``()``."""
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    if names == ("none",):
        return ()
    if not names or any(n not in AXIS_NAMES for n in names) or len(set(names)) < len(names):
        raise UsageError(f"--vary = {text}: allowed is a comma-separated subset of {', '.join(AXIS_NAMES)}, or none")
    return names


def _progress(header: str) -> Any:
    """Progress lines on stderr: ``header`` once the inputs are checked (before the first batch),
    then the vehicles done after each batch (the first includes the compilation)."""
    start = time.perf_counter()

    def show(done: int, total: int) -> None:
        if done == 0:
            eprint(header, flush=True)
            return
        elapsed = time.perf_counter() - start
        eprint(f"  {done}/{total} vehicle runs simulated, {elapsed:.1f} s", flush=True)

    return show


def _ordinal(p: float) -> str:
    """``53`` -> ``53rd`` (a percentile rounded to a whole number)."""
    n = int(round(p))
    suffix = "th" if 10 <= n % 100 <= 20 else {1: "st", 2: "nd", 3: "rd"}.get(n % 10, "th")
    return f"{n}{suffix}"


def verdict_text(r: Replay) -> str:
    """The one-paragraph verdict the command prints: the study's own variant, then (with several
    variants) which assumptions the log contradicts, by the corrected and the uncorrected rule."""
    c, v = r.comparison, r.own.corrected
    seconds = c.t.size * (c.t[1] - c.t[0])
    others = f" (segment {r.segment} of {r.segments}; --segment replays another)" if r.segments > 1 else ""
    head = "typical of the model" if v.typical else "NOT typical of the model"
    div = f"; {r.diverged} simulated runs diverged (their error counts as the cap)" if r.diverged else ""
    own = f" under the study's own assumptions ({r.own.variant.label})" if len(r.variants) > 1 else ""
    text = (
        f"{r.log}{others}: {seconds:g} s replayed from reference time {r.start:g} s against {r.study} cell {r.cell}, "
        f"{r.vehicles} simulated runs from the logged start{own}{div}. Over t >= {r.transient:g} s the log's mean "
        f"error {c.mean_error:.4g} m lies at the {_ordinal(v.error_percentile)} percentile of the simulated runs' "
        f"(median {np.median(c.sim_mean_error):.4g} m), its switching rate {c.switching_rate:.3g} changes/s at the "
        f"{_ordinal(v.switching_percentile)} (median {np.median(c.sim_switching_rate):.3g}/s); "
        f"{100 * v.inside_fraction:.0f} % of its samples lie inside the 5-95 % band (a simulated run's median: "
        f"{100 * np.median(c.sim_inside):.0f} %). Verdict: {head} ({v.rule})."
    )
    fixed = " ".join(f"{n[0].upper()}{n[1:]}." for n in r.notes)
    if len(r.variants) == 1:
        return f"{text} {fixed}".rstrip()
    text += f" Under the {len(r.variants)} assumption variants (table below): {r.explanation()}."
    plain = r.explanation(corrected=False)
    same = plain == r.explanation()
    text += f" Uncorrected ({TYPICAL_RANGE[0]:g}-{TYPICAL_RANGE[1]:g}): {'the same' if same else plain}."
    return f"{text} {fixed}".rstrip()


def variants_table(r: Replay) -> str:
    """The table of the variants: one row each (``*``: the study's own), the simulated medians of
    the judged statistics, the log's percentiles among them (5 significant digits: a rounded 4.95
    would read as inside a band from 5), the inside fraction and both verdicts."""
    c = r.comparison
    lo, hi = r.own.corrected.typical_range
    head = (
        f"assumption variants: the log's mean error {c.mean_error:.4g} m and switching rate {c.switching_rate:.3g}/s "
        f"(t >= {r.transient:g} s) among each variant's {r.vehicles} runs; typical band [{lo:g}, {hi:g}] % "
        f"(Bonferroni, {len(r.variants)} variants; uncorrected [{TYPICAL_RANGE[0]:g}, {TYPICAL_RANGE[1]:g}] %)"
    )
    cols = (
        "",
        "velocity",
        "lag",
        "disturbance",
        "err p50 [m]",
        "err pct",
        "sw p50 [1/s]",
        "sw pct",
        "inside",
        "verdict",
        "uncorrected",
    )
    rows = [cols]
    for v in r.variants:
        x, u, w = v.variant, v.comparison.verdict, v.corrected
        lag = f"fitted ({x.tau:g} s)" if x.lag == "fitted" else "off"
        rows.append(
            (
                "*" if x.own else "",
                x.velocity,
                lag,
                x.disturbance,
                f"{np.median(v.comparison.sim_mean_error):.4g}",
                f"{u.error_percentile:.5g}",
                f"{np.median(v.comparison.sim_switching_rate):.3g}",
                f"{u.switching_percentile:.5g}",
                f"{100 * u.inside_fraction:.0f} %",
                "typical" if w.typical else "NOT typical",
                "typical" if u.typical else "NOT typical",
            )
        )
    widths = [max(len(row[j]) for row in rows) for j in range(len(cols))]
    lines = ["  ".join(cell.ljust(wd) for cell, wd in zip(row, widths, strict=True)).rstrip() for row in rows]
    div = [f"{v.variant.label}: {v.diverged} runs diverged" for v in r.variants if v.diverged]
    return "\n".join([head, *lines, *(["(" + "; ".join(div) + ")"] if div else []), "(*: the study's own)"])


def _figures(r: Replay, out: RunFolder) -> list[Path]:
    """``replay_error.png`` and ``replay_switching.png`` of the study's own variant in ``out``."""
    figures = figure_module("replay")
    c = r.comparison
    title = f"{Path(r.log).name} vs {Path(r.study).name} cell {r.cell} ({r.vehicles} runs)"
    return [
        figures.replay_error(
            c.t, c.bands, c.log_error, out.figure_path("replay_error.png"), transient=r.transient, title=title
        ),
        figures.replay_switching(
            c.window_t,
            c.rate_bands,
            c.log_rates,
            out.figure_path("replay_switching.png"),
            window=SWITCH_WINDOW,
            transient=r.transient,
            title=title,
        ),
    ]


def run(args: argparse.Namespace) -> int:
    for name in ("vehicles", "chunk"):
        value = getattr(args, name)
        if value is not None and value < (2 if name == "vehicles" else 1):
            raise UsageError(f"--{name} = {value}: allowed is an integer >= {2 if name == 'vehicles' else 1}")
    if args.cell < 0 or args.segment < 0:
        name = "cell" if args.cell < 0 else "segment"
        raise UsageError(f"--{name} = {getattr(args, name)}: allowed is an integer >= 0")
    vary = _axes(args.vary)
    enable_x64(args.x64)
    study = load_study_file(args.study, quick=args.quick)
    log = read_log(args.log)
    folder = RunFolder(args.out, "replay")
    folder.check(force=args.force)
    check_references(study)  # as every command that runs a study: its references and plausibility warnings
    options = ReplayOptions(
        cell=args.cell,
        segment=args.segment,
        offset=args.offset,
        vehicles=args.vehicles,
        transient=args.transient,
        chunk=args.chunk,
        vary=vary,
    )
    plan = plan_replay(log, study, options)  # bad options: one line, exit 2, before the folder is opened
    header = f"replay: {log.path} ({log.duration:g} s, {len(log.segments)} segment(s)) against {study.path}"
    t0 = time.perf_counter()
    with folder.open(command=args.command_line, inputs=replay_inputs(log, study), options=options) as out:
        with StopOnSignal("stopping (no results written; meta.json says complete = false) ...", interrupt=True):
            r = replay(log, study, options, plan=plan, progress=_progress(header))
        written = save_replay(out, r)
        figures = [] if args.no_figures else _figures(r, out)
        out.finish(figures=figures, typical=r.own.corrected.typical, vehicles=r.vehicles, seed=r.seed)
    print(verdict_text(r))
    if len(r.variants) > 1:
        print(variants_table(r))
    for w in [*written, *figures]:
        print(f"wrote {w}")
    print(f"done in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return 0
