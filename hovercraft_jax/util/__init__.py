"""Utilities below every layer: atomic file output, provenance, the default XLA:CPU flags."""

from .io import DiskFullError, atomic_write_bytes, atomic_write_text, atomic_write_with
from .provenance import environment, git_commit, git_dirty, package_version
from .xla_flags import cpu_has_avx512, cpu_xla_flags, vector_width

__all__ = [
    "DiskFullError",
    "atomic_write_bytes",
    "atomic_write_text",
    "atomic_write_with",
    "cpu_has_avx512",
    "cpu_xla_flags",
    "environment",
    "git_commit",
    "git_dirty",
    "package_version",
    "vector_width",
]
