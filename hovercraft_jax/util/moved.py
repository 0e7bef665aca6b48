"""Old names that keep working: a name renamed for what it is, or a module moved, still imports,
with a :class:`DeprecationWarning` that names its new home (so code written against an earlier
release runs, and says what to change)."""

from __future__ import annotations

import importlib
import warnings
from collections.abc import Callable, Mapping
from typing import Any

__all__ = ["moved_module", "renamed_names"]


def _warn(old: str, new: str) -> None:
    warnings.warn(f"{old} is now {new}", DeprecationWarning, stacklevel=3)


def renamed_names(module: str, renamed: Mapping[str, str], namespace: Mapping[str, Any]) -> Callable[[str], Any]:
    """A module ``__getattr__`` (PEP 562) for ``module``: an old name of ``renamed`` (old: new)
    gives the object now called ``namespace[new]``, with a warning naming it.

    ```pycon
    >>> import warnings
    >>> getattr_ = renamed_names("pkg", {"old": "new"}, {"new": 42})
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     value = getattr_("old")
    >>> value, str(caught[0].message)
    (42, 'pkg.old is now pkg.new')

    ```
    """

    def __getattr__(name: str) -> Any:
        if name not in renamed:
            raise AttributeError(f"module {module!r} has no attribute {name!r}")
        _warn(f"{module}.{name}", f"{module}.{renamed[name]}")
        return namespace[renamed[name]]

    return __getattr__


def moved_module(old: str, new: str, renamed: Mapping[str, str] | None = None) -> Callable[[str], Any]:
    """The ``__getattr__`` of a module kept at its old dotted path ``old``: every name is looked
    up in ``new`` (under its new name where ``renamed`` gives one), with a warning naming it."""

    def __getattr__(name: str) -> Any:
        if name.startswith("__"):
            raise AttributeError(name)
        target = (renamed or {}).get(name, name)
        value = getattr(importlib.import_module(new), target)
        _warn(f"{old}.{name}", f"{new}.{target}")
        return value

    return __getattr__
