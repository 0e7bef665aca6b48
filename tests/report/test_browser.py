"""The reports and the documentation site in a real browser: Debian's headless Chromium, driven by
Playwright's Python package (no browser download), opens each page from ``file://`` with every
other request aborted.  A report of ``results/radius``, ``results/theorem6`` and
``results/tune/experiment`` (made here by the current code) must show no console error, make no
request outside the file, decode every image, carry its title and its verdict table, and look like
a page (a screenshot that is not blank); the built site's home page and one tutorial page too.

Under ``CI=true`` a missing Chromium, Playwright or built site fails; outside CI they skip."""

from __future__ import annotations

import io
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hovercraft_jax.report import render_report, report_title, run_section, write_html_report
from hovercraft_jax.study.run_folder import load_run

ROOT = Path(__file__).resolve().parents[2]
CI = os.environ.get("CI", "").lower() == "true"
#: the committed run folders a report is opened of, and the verdict rows each must show: a sweep's
#: one "states no verdict" row, the seven claims of Theorem 6, one row per line of a tuning's
#: validation.csv (None: counted from the file)
REPORTED = {
    "radius": ("results/radius", 1),
    "theorem6": ("results/theorem6", 7),
    "tune": ("results/tune/experiment", None),
}
#: the switches of a quiet, offline, throw-away headless Chromium
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]

pytestmark = pytest.mark.slow


def _missing(what: str) -> None:
    if CI:
        pytest.fail(f"{what} (CI=true: the browser test never skips)")
    pytest.skip(what)


def _chromium() -> str:
    path = shutil.which("chromium") or ("/usr/bin/chromium" if Path("/usr/bin/chromium").is_file() else None)
    if path is None:
        _missing("no chromium on PATH: apt-get install -y chromium")
    return str(path)


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    try:
        from playwright.sync_api import sync_playwright
    except ModuleNotFoundError:
        _missing("the playwright Python package is not installed (pip install playwright)")
    exe = _chromium()
    with tempfile.TemporaryDirectory(prefix="chromium-profile-") as profile, sync_playwright() as pw:
        context = pw.chromium.launch_persistent_context(
            profile, executable_path=exe, headless=True, args=CHROMIUM_ARGS, viewport={"width": 1280, "height": 900}
        )
        outside: list[str] = []

        def route(r: Any) -> None:  # the network is off: only the file itself (and its data: URLs) loads
            url = r.request.url
            if url.startswith(("file://", "data:")):
                r.continue_()
            else:
                outside.append(url)
                r.abort()

        context.route("**/*", route)
        context.outside = outside  # type: ignore[attr-defined]
        try:
            yield context
        finally:
            context.close()


def _open(context: Any, path: Path, shot: Path | None = None) -> dict[str, Any]:
    """Open ``path`` from file://: its title, console errors, requests outside the file, images
    (natural width) and screenshot (PNG bytes, also written to ``shot``)."""
    context.outside.clear()
    page = context.new_page()
    errors: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(path.resolve().as_uri(), wait_until="load")
    page.wait_for_load_state("networkidle")
    widths = page.eval_on_selector_all(
        "img", "els => els.map(e => [e.getAttribute('alt') || e.src.slice(0, 40), e.complete ? e.naturalWidth : 0])"
    )
    png = page.screenshot(full_page=False)
    if shot is not None:
        shot.write_bytes(png)
    found = {
        "title": page.title(),
        "errors": list(errors),
        "outside": list(context.outside),
        "images": widths,
        "png": png,
        "verdict_rows": page.locator("table.verdicts tbody tr").count(),
        "verdict_tables": page.locator("table.verdicts").count(),
    }
    page.close()
    return found


def _not_blank(png: bytes) -> tuple[float, int]:
    """(fraction of pixels that are not the page's background, distinct colours) of a screenshot."""
    import matplotlib.image as mpimg

    img = mpimg.imread(io.BytesIO(png), format="png")[..., :3]
    flat = (img.reshape(-1, 3) * 255).astype(np.uint8)
    colours, counts = np.unique(flat, axis=0, return_counts=True)
    background = colours[np.argmax(counts)]
    return float(np.mean(np.any(flat != background, axis=1))), len(colours)


@pytest.mark.parametrize("name", sorted(REPORTED))
def test_report_in_a_browser(browser: Any, name: str, tmp_path_factory: pytest.TempPathFactory) -> None:
    folder, rows = REPORTED[name]
    if rows is None:
        rows = len((ROOT / folder / "validation.csv").read_text(encoding="utf-8").strip().splitlines()) - 1
    run = load_run(ROOT / folder)
    out = tmp_path_factory.mktemp("reports") / f"{name}.html"
    write_html_report(out, render_report([run]))
    shots = Path(os.environ.get("HOVERCRAFT_SCREENSHOTS", tmp_path_factory.mktemp("shots")))
    page = _open(browser, out, shots / f"report_{name}.png")
    assert page["errors"] == []
    assert page["outside"] == []
    expected_images = len(run_section(run, 0).figures)
    assert len(page["images"]) == expected_images > 0
    assert all(w > 0 for _, w in page["images"]), page["images"]
    assert page["title"] == report_title([run_section(run, 0)])
    assert page["verdict_tables"] == 1 and page["verdict_rows"] == rows
    inked, colours = _not_blank(page["png"])
    assert inked > 0.05 and colours > 50, (inked, colours)


def _site() -> Path:
    site = Path(os.environ.get("HOVERCRAFT_SITE", ROOT / "site"))  # `mkdocs build` writes site/
    if not (site / "index.html").is_file():
        _missing(f"{site}/index.html: the documentation is not built (mkdocs build)")
    return site


def test_docs_in_a_browser(browser: Any, tmp_path_factory: pytest.TempPathFactory) -> None:
    site = _site()
    tutorials = sorted((site / "tutorials").glob("*/index.html")) or sorted((site / "tutorials").glob("*.html"))
    assert tutorials, f"{site}/tutorials: no tutorial page built"
    shots = Path(os.environ.get("HOVERCRAFT_SCREENSHOTS", tmp_path_factory.mktemp("shots")))
    for path, shot in ((site / "index.html", "docs_home.png"), (tutorials[0], "docs_tutorial.png")):
        page = _open(browser, path, shots / shot)
        assert page["errors"] == [], path
        assert page["outside"] == [], path
        assert all(w > 0 for _, w in page["images"]), (path, page["images"])
        assert "hovercraft" in page["title"].lower(), page["title"]
        inked, colours = _not_blank(page["png"])
        assert inked > 0.02 and colours > 20, (path, inked, colours)
