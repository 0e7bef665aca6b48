"""Provenance: what code, on what software and devices, wrote a result.

:func:`environment` is the one metadata builder; every command that writes a
``meta.json`` (or a report's ``meta`` section) starts from it and adds its own fields.
"""

from __future__ import annotations

import os
import platform
import subprocess
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["package_version", "git_commit", "git_dirty", "environment"]

_HERE = Path(__file__).resolve().parent


def package_version() -> str:
    """The installed version of hovercraft-jax (``0+unknown`` when it is not installed)."""
    try:
        return metadata.version("hovercraft-jax")
    except metadata.PackageNotFoundError:
        return "0+unknown"


def _git(*args: str) -> subprocess.CompletedProcess[str] | None:
    try:
        return subprocess.run(["git", *args], cwd=_HERE, capture_output=True, text=True, timeout=5)
    except (OSError, subprocess.SubprocessError):
        return None


def git_commit() -> str | None:
    """The commit of the package's git checkout (None outside one)."""
    out = _git("rev-parse", "HEAD")
    return (out.stdout.strip() or None) if out is not None and out.returncode == 0 else None


def git_dirty() -> bool | None:
    """Whether the package's checkout has uncommitted changes to tracked files (None outside one)."""
    out = _git("status", "--porcelain", "--untracked-files=no")  # the whole checkout, from any folder in it
    return bool(out.stdout.strip()) if out is not None and out.returncode == 0 else None


def environment() -> dict[str, Any]:
    """Versions, devices, precision and code state of this process (JSON-ready)."""
    import jax  # noqa: PLC0415 - not at import: ``hovercraft-mc --version`` reads the package version without JAX

    return {
        "package": package_version(),
        "jax": jax.__version__,
        "numpy": np.__version__,
        "python": platform.python_version(),
        "device": str(jax.devices()[0]),
        "backend": jax.default_backend(),
        "devices": len(jax.devices()),
        "x64": bool(jax.config.read("jax_enable_x64")),
        "cpu_count": os.cpu_count(),
        "xla_flags": os.environ.get("XLA_FLAGS", ""),  # device count, vector width (results do not depend on them)
        "git_commit": git_commit(),
        "git_dirty": git_dirty(),
    }
