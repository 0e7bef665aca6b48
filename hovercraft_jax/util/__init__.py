"""Utilities below every layer: atomic file output and provenance."""

from .io import DiskFullError, atomic_write_bytes, atomic_write_text, atomic_write_with
from .provenance import environment, git_commit, git_dirty, package_version

__all__ = [
    "DiskFullError",
    "atomic_write_bytes",
    "atomic_write_text",
    "atomic_write_with",
    "environment",
    "git_commit",
    "git_dirty",
    "package_version",
]
