"""Control laws in studies: a cell's law and its gains (a plugin imported, checked against the
interface and registered under its controller name), and the commands that need a particular law."""

from __future__ import annotations

import difflib
from typing import Any

import numpy as np

from ..core.control_law import gain_names, has_smoothed, is_built_in, law_of, own_gains, register_law
from ..core.law_check import interface_problem
from ..core.params import Gains
from ..mc import GAIN_FIELDS
from .parse import Study
from .schema import LAW_GAIN_PREFIX, LAW_SPREAD_PREFIX, CellConfig, StudyError
from .trajectories import load_law

__all__ = ["law_study", "law_gains", "require_paper_law", "require_smoothed"]


def law_study(cfg: CellConfig) -> str:
    """The study file a resolved cell's plugin controller names (for error lines)."""
    return cfg.controller.partition("@")[2] or "<study>"


def law_gains(cfg: CellConfig) -> tuple[Any, Any]:
    """The gains of the cell's law and the relative spreads of a plugin's: ``(Gains, None)`` for a
    law on the paper's gains (``gains.*``: the built-in laws, and a plugin whose ``gains_type`` is
    :class:`~hovercraft_jax.core.params.Gains`), ``(the plugin's gains_type, spreads)`` for a plugin
    with gains of its own, imported now
    (registered under its controller name, :func:`~hovercraft_jax.core.control_law.register_law`):
    each gain its default or ``controller_gains.NAME``, checked by the plugin's own validator, each
    spread ``controller_spread.NAME`` or ``spread.gains``.  A failure is one :class:`StudyError` line."""
    builtin = Gains(**{n: float(getattr(cfg.gains, n)) for n in (*GAIN_FIELDS, "theta_max")})
    where = law_study(cfg)
    if is_built_in(cfg.controller):
        if cfg.controller_gains or cfg.controller_spread:
            name, value = (cfg.controller_gains or cfg.controller_spread)[0]
            prefix = LAW_GAIN_PREFIX if cfg.controller_gains else LAW_SPREAD_PREFIX
            raise StudyError(
                f"{where}: {prefix}{name} = {value!r}: allowed only with a plugin controller that has gains "
                f"of its own (controller = {cfg.controller!r} takes the gains.* keys)"
            )
        return builtin, None
    law = load_law(cfg.controller, where=f"{where}: controller")
    problem = interface_problem(law)
    if problem is not None:
        raise StudyError(f"{where}: controller = {cfg.controller.partition('@')[0]!r}: {problem}")
    register_law(cfg.controller, law)
    names = gain_names(law) if own_gains(cfg.controller) else ()
    for prefix, pairs in ((LAW_GAIN_PREFIX, cfg.controller_gains), (LAW_SPREAD_PREFIX, cfg.controller_spread)):
        for name, value in pairs:
            if name not in names:
                close = difflib.get_close_matches(name, names, n=1)
                hint = f"did you mean {prefix}{close[0]!r}? " if close else ""
                raise StudyError(
                    f"{where}: {prefix}{name} = {value!r}: unknown gain of controller "
                    f"{cfg.controller.partition('@')[0]!r}; {hint}allowed is "
                    + (f"one of {list(names)}" if names else "none (its gains_type is Gains: it takes gains.*)")
                )
    values = dict(cfg.controller_gains)
    try:
        gains = law.gains_type(**{n: float(v) for n, v in values.items()})
    except (TypeError, ValueError) as exc:
        raise StudyError(f"{where}: {LAW_GAIN_PREFIX}{' '.join(str(exc).split())}") from None
    if not own_gains(cfg.controller):
        return builtin, None
    spread = dict(cfg.controller_spread)
    return gains, np.asarray([float(spread.get(n, cfg.spread.gains)) for n in names], float)


def require_paper_law(
    study: Study, command: str, why: str = "checks the claims of Theorem 6, which are about the paper's law"
) -> None:
    """``command`` works only for the paper's law (it checks claims about it: Theorem 6; or, ``why``,
    it needs the law's structure): every cell's ``controller`` must be ``"paper"`` (a
    :class:`StudyError` line naming the first cell that is not)."""
    for i, cfg in enumerate(study.cells()):
        if cfg.controller != "paper":
            cell = f" in {study.cell_label(i)}" if study.axes else ""
            raise StudyError(
                f"{study.path}: controller = {cfg.controller.partition('@')[0]!r}{cell}: allowed is 'paper' "
                f"({command} {why})"
            )


def require_smoothed(study: Study, what: str) -> None:
    """``what`` (the worst-case search's gradient method) differentiates a smoothed surrogate of
    the law: every cell's law must give one (``smooth_control``; the paper's does, the baselines do
    not); a :class:`StudyError` line naming the first cell whose law does not."""
    for i, cfg in enumerate(study.cells()):
        if not is_built_in(cfg.controller):
            law_gains(cfg)  # imports and registers the plugin
        if not has_smoothed(law_of(cfg.controller)):
            cell = f" in {study.cell_label(i)}" if study.axes else ""
            raise StudyError(
                f"{study.path}: controller = {cfg.controller.partition('@')[0]!r}{cell}: gives no smoothed "
                f"variant (smooth_control); {what} needs one: allowed is another method (cem, random)"
            )
