"""The mkdocs hook that adds the generated reference pages (:mod:`reference`, the generator, in
this folder) and serves the committed files the pages show: the study-file guide, the benchmark
and Theorem 6 reports (:data:`reference.SERVED`) and every figure and HTML report under
``results/``."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from typing import Any

from mkdocs.structure.files import File


def _generator() -> Any:
    """``docs/hooks/reference.py``, loaded by path (mkdocs loads a hook as a file, not a package)."""
    spec = importlib.util.spec_from_file_location("hovercraft_docs_reference", Path(__file__).with_name("reference.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


reference = _generator()


def on_files(files: Any, config: Any) -> Any:
    """Add the generated pages, the study-file guide and the committed figures and reports."""
    for uri, function in reference.PAGES.items():
        files.append(File.generated(config, uri, content=getattr(reference, function)()))
    for uri, source in reference.SERVED.items():
        files.append(File.generated(config, uri, abs_src_path=str(source)))
    for p in sorted(reference.RESULTS.rglob("*")):
        if p.suffix in reference.COPIED_SUFFIXES and p.is_file() and "cells" not in p.parts:
            uri = p.relative_to(reference.ROOT).as_posix()
            if files.get_file_from_path(uri) is None:
                files.append(File.generated(config, uri, abs_src_path=str(p)))
    return files
