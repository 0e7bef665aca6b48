"""Reading the files a study names, and the one-line messages of what is wrong in them
(``FILE: key = value: allowed is ...``, with a did-you-mean for an unknown key)."""

from __future__ import annotations

import difflib
import math
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .folder_lock import RunFolderError
from .schema import StudyError

__all__ = [
    "show",
    "key_text",
    "unknown_key",
    "check_value",
    "read_layer",
    "analysis_table",
    "layered_options",
    "read_toml",
    "input_path",
    "run_file_bytes",
]


def show(value: Any, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def key_text(key: Any) -> str:
    """A key as written in a message: itself when plain printable text, else its ``repr`` (so a
    key holding a newline or control character keeps the message on one line)."""
    return key if isinstance(key, str) and key and key.isprintable() and key.strip() == key else repr(key)


def unknown_key(path: str, table: str, key: str, value: Any, known: list[str]) -> StudyError:
    full = f"{table}.{key_text(key)}" if table else key_text(key)
    close = difflib.get_close_matches(key, known, n=1, cutoff=0.6)
    if close:
        hint = f"did you mean {(table + '.' + close[0]) if table else close[0]!r}?"
    else:
        shown = sorted(known)
        hint = "allowed keys: " + ", ".join(shown[:10]) + (", ..." if len(shown) > 10 else "")
    return StudyError(f"{path}: {full} = {show(value)}: unknown key; {hint}")


def check_value(path: str, key: str, value: Any, validator: Callable[[Any], str | None]) -> None:
    msg = validator(value)
    if msg is not None:
        finite = isinstance(value, float) and not math.isfinite(value)
        raise StudyError(f"{path}: {key} = {show(value)}: {'must be finite; ' if finite else ''}allowed is {msg}")


def read_layer(
    path: str, table: str, layer: dict[str, Any], values: dict[str, Any], checks: dict[str, Callable[[Any], str | None]]
) -> None:
    """Validate the keys and values of table ``table`` (``layer``: its parsed keys and values)
    against ``checks`` (key -> validator) into ``values`` (lists as tuples, the form of the
    frozen option dataclasses); an unknown key or a refused value is one :class:`StudyError` line."""
    for k, v in layer.items():
        if k not in checks:
            raise unknown_key(path, table, k, v, list(checks))
        check_value(path, f"{table}.{k}", v, checks[k])
        values[k] = tuple(v) if isinstance(v, list) else v


def analysis_table(path: str, name: str, table: Any) -> tuple[dict[str, Any], dict[str, Any]]:
    """An analysis table ``[name]`` of a study file (``table``: as parsed, ``{}`` where the file
    has none) without its ``quick`` sub-table, and that sub-table (``{}`` where absent); a
    :class:`StudyError` where either is not a table."""
    if not isinstance(table, dict):
        raise StudyError(f"{path}: {name} = {show(table)}: allowed is a table ([{name}])")
    main = dict(table)
    quick = main.pop("quick", {})
    if not isinstance(quick, dict):
        raise StudyError(f"{path}: {name}.quick = {show(quick)}: allowed is a table ([{name}.quick])")
    return main, quick


def layered_options(
    path: str,
    name: str,
    table: Any,
    *,
    read: Callable[[str, dict[str, Any], dict[str, Any]], None],
    build: Callable[[dict[str, Any], dict[str, Any]], Any],
    quick: bool,
) -> Any:
    """The options an analysis table ``[name]`` sets (``table`` as parsed, ``{}`` where the file
    has none), with ``quick`` its ``[name.quick]`` sub-table applied over it.  ``read(table name,
    layer, values)`` checks one layer into ``values``; ``build(values, sub-table)`` makes (and
    checks) the options of resolved values (the sub-table ``{}`` for the options without it).
    Both layers and both options are checked whether ``quick`` is given or not."""
    main, sub = analysis_table(path, name, table)
    values: dict[str, Any] = {}
    read(name, main, values)
    quick_values = dict(values)
    read(f"{name}.quick", sub, quick_values)
    full = build(values, {})
    fast = build(quick_values, sub)
    return fast if quick else full


def read_toml(path: str | Path) -> dict[str, Any]:
    """Parse a TOML file; every failure is one :class:`StudyError` line (syntax errors
    carry their line number)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise StudyError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise StudyError(f"{path}: is a folder; allowed is a study file (TOML)") from None
    except UnicodeDecodeError as exc:
        raise StudyError(f"{path}: cannot read: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except OSError as exc:
        raise StudyError(f"{path}: cannot read: {exc.strerror or exc}") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise StudyError(f"{path}: malformed TOML: {' '.join(str(exc).split())}") from None


def input_path(study_path: str | Path, value: str) -> Path:
    """The file a file-valued key (:data:`~.schema.FILE_KEYS`) names: ``value`` relative to the
    folder of the study file ``study_path`` (an absolute ``value`` as it is)."""
    return Path(study_path).parent / Path(value).expanduser()


def run_file_bytes(run: Any, name: str) -> bytes:
    """The bytes of file ``name`` of a run folder read back (a :class:`~.run_folder.Run`: typed
    loosely, as the run folder's module reads study files through this one); a
    :class:`~.folder_lock.RunFolderError` in one line when the run has no such file or it is
    unreadable.  For a file shown as it is (a figure embedded in a report)."""
    if name not in run.files:
        raise RunFolderError(f"{run.path / name}: no such file; allowed is one of {', '.join(run.files)}")
    try:
        return (Path(run.path) / name).read_bytes()
    except OSError as exc:
        raise RunFolderError(f"{run.path / name}: unreadable ({exc.strerror or exc})") from None
