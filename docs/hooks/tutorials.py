"""The mkdocs hook that runs every tutorial at build time.

Each tutorial (``docs/tutorials/*.py``, jupytext percent format) is executed in its own kernel,
started in ``docs/tutorials/`` (each tutorial's first, hidden cell moves to a scratch folder of
its own), several at a time: the tutorials run ``hovercraft-mc`` commands whose time is mostly
single-threaded compilation, so two at once use a 2-core machine's cores. A cell that raises, or
a shell cell whose command exits non-zero, fails the build. mkdocs-jupyter then renders the
executed notebooks (``execute: false`` in ``mkdocs.yml``: nothing runs twice).

Set ``HOVERCRAFT_DOCS_WORKERS`` to choose how many tutorials run at once (default 2).

The commands share one persistent JAX compilation cache, ``.cache/jax-docs`` (unless
``JAX_COMPILATION_CACHE_DIR`` is set): a program compiled once, by an earlier tutorial or an
earlier build, is loaded, not compiled again; every cell still runs.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import jupytext
import nbformat
from mkdocs.exceptions import PluginError
from mkdocs.plugins import event_priority
from mkdocs.utils import log
from nbclient import NotebookClient

ROOT = Path(__file__).resolve().parents[2]
#: the compilation cache the tutorials' commands share (their processes inherit the environment)
JAX_CACHE = ROOT / ".cache" / "jax-docs"
#: seconds a single cell may run before the build fails
CELL_TIMEOUT = 600
#: where the executed notebooks go (a folder named tutorials/, which mkdocs.yml's include pattern matches)
_OUT = Path(tempfile.mkdtemp(prefix="hovercraft-docs-")) / "tutorials"
#: page source (``tutorials/NAME.py``) -> its executed notebook, for :func:`on_nav`
_EXECUTED: dict[str, str] = {}


def execute_tutorial(source: Path, out_dir: Path) -> tuple[Path, float]:
    """Run every cell of the jupytext file ``source`` in a fresh kernel started in its folder and
    write the executed notebook to ``out_dir``; returns its path and the wall time [s]. Raises
    ``nbclient.exceptions.CellExecutionError`` naming the cell when a cell fails."""
    t0 = time.perf_counter()
    nb = jupytext.read(source)
    NotebookClient(
        nb,
        timeout=CELL_TIMEOUT,
        kernel_name="python3",
        # the kernel's own notices (its TCP transport on localhost) are not the build's warnings
        extra_arguments=["--IPKernelApp.log_level=ERROR"],
        resources={"metadata": {"path": str(source.parent)}},
    ).execute()
    out = out_dir / f"{source.stem}.ipynb"
    nbformat.write(nb, out)
    return out, time.perf_counter() - t0


def execute_all(sources: list[Path], out_dir: Path, workers: int) -> dict[Path, tuple[Path, float]]:
    """:func:`execute_tutorial` of every source, ``workers`` at a time: source -> (notebook, seconds)."""
    with ThreadPoolExecutor(max_workers=max(1, workers)) as pool:
        futures = {s: pool.submit(execute_tutorial, s, out_dir) for s in sources}
        return {s: f.result() for s, f in futures.items()}


@event_priority(50)  # before mkdocs-jupyter reads the tutorials
def on_files(files: Any, config: Any) -> Any:
    """Execute the tutorials and point their pages at the executed notebooks."""
    pages = [f for f in files if f.src_uri.startswith("tutorials/") and f.src_uri.endswith(".py")]
    sources = [Path(f.abs_src_path) for f in pages]
    workers = int(os.environ.get("HOVERCRAFT_DOCS_WORKERS", "2"))
    if "JAX_COMPILATION_CACHE_DIR" not in os.environ:
        os.environ["JAX_COMPILATION_CACHE_DIR"] = str(JAX_CACHE)
        os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")
    _OUT.mkdir(parents=True, exist_ok=True)
    os.environ["HOVERCRAFT_DOCS_SCRATCH"] = str(_OUT.parent)  # each tutorial's scratch folder goes here
    done = execute_all(sources, _OUT, workers)
    for f, source in zip(pages, sources, strict=True):
        notebook, seconds = done[source]
        log.info(f"tutorial {f.src_uri} executed in {seconds:.1f} s")
        f.abs_src_path = _EXECUTED[f.src_uri] = str(notebook)
    return files


def on_nav(nav: Any, config: Any, files: Any) -> Any:
    """Point the tutorial pages' files at the executed notebooks again: mkdocs-jupyter wraps each
    file in an object of its own, whose source path is computed anew from the ``.py`` file."""
    for f in files:
        if f.src_uri in _EXECUTED:
            f.abs_src_path = _EXECUTED[f.src_uri]
    return nav


def on_post_page(output: str, page: Any, config: Any) -> str:
    """Fail the build when a tutorial page was not rendered from its executed notebook (its text
    would be the ``.py`` source read as Markdown, without outputs) or shows no figure (every
    tutorial ends in one)."""
    if page.file.src_uri in _EXECUTED and (
        "jupyter-wrapper" not in output or 'src="data:image/png;base64,' not in output
    ):
        raise PluginError(
            f"{page.file.src_uri}: not rendered from its executed notebook {_EXECUTED[page.file.src_uri]}"
        )
    return output


def on_post_build(config: Any) -> None:
    """Remove the executed notebooks and the tutorials' scratch folders (the site has its copies)."""
    shutil.rmtree(_OUT.parent, ignore_errors=True)
