"""Reading the files a study names, and the one-line messages of what is wrong in them
(``FILE: key = value: allowed is ...``, with a did-you-mean for an unknown key)."""

from __future__ import annotations

import difflib
import math
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .schema import StudyError

__all__ = ["show", "key_text", "unknown_key", "check_value", "read_toml", "input_path"]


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
