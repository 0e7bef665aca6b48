"""``render_report``: one self-contained HTML page of run folders of every kind, read back from the
page's own markup (stdlib ``html.parser``) and compared with the folders' files read here."""

from __future__ import annotations

import base64
import csv
import html
import json
import shlex
import shutil
import warnings
from html.parser import HTMLParser
from pathlib import Path

import pytest

from hovercraft_jax.report import ReportError, render_report, write_html_report
from hovercraft_jax.study.run_folder import KINDS, RunFolder, RunFolderError, load_run

ROOT = Path(__file__).resolve().parents[2]
#: a committed folder of each kind that has one (simulate and bench are made below)
COMMITTED = {
    "sweep": "results/radius",
    "theorem6": "results/theorem6",
    "worst-case": "results/worstcase",
    "tail": "results/tail",
    "tune": "results/tune/experiment",
    "replay": "results/replay",
    "calibrate": "results/calibrate",
    "sensitivity": "results/sensitivity",
    "certify": "results/certify/run",
}


class Page(HTMLParser):
    """The parts of a report a test reads: title, every tag's attributes, the verdict tables' cells."""

    def __init__(self, text: str) -> None:
        super().__init__(convert_charrefs=True)
        self.tags: list[tuple[str, dict[str, str]]] = []
        self.title = ""
        self._in_title = False
        self.verdict_cells: list[list[str]] = []
        self._verdicts = 0
        self._cell: list[str] | None = None
        self.feed(text)

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = {k: v or "" for k, v in attrs}
        self.tags.append((tag, a))
        self._in_title = tag == "title"
        if tag == "table" and "verdicts" in a.get("class", "").split():
            self._verdicts += 1
            self.verdict_cells.append([])
        if tag == "td" and self._verdicts:
            self._cell = []

    def handle_endtag(self, tag: str) -> None:
        if tag == "title":
            self._in_title = False
        if tag == "td" and self._cell is not None:
            self.verdict_cells[-1].append(" ".join("".join(self._cell).split()))
            self._cell = None
        if tag == "table" and self._verdicts:
            self._verdicts -= 1

    def handle_data(self, data: str) -> None:
        if self._in_title:
            self.title += data
        if self._cell is not None:
            self._cell.append(data)

    def of(self, tag: str) -> list[dict[str, str]]:
        return [a for t, a in self.tags if t == tag]


def _own_pngs(folder: Path) -> list[Path]:
    """The PNG files of a run folder, its nested run folders' (own meta.json) left out."""
    out = []
    for p in sorted(folder.rglob("*.png")):
        inside = p.relative_to(folder).parents
        if not any((folder / d / "meta.json").is_file() for d in list(inside)[:-1]):
            out.append(p)
    return out


def _simulate_folder(path: Path) -> Path:
    """A simulate run folder: the trajectory CSV the command writes (columns of its docs)."""
    cols = ["t", "x", "y", "theta", "vx", "vy", "omega", "x_ref", "y_ref", "theta_d", "Fs", "Fp"]
    with RunFolder(path, "simulate").open(command=["hovercraft-mc", "simulate", "--out", str(path)]) as run:
        run.write_csv("trajectory.csv", cols, [[0.04 * i] + [0.1 * i] * (len(cols) - 1) for i in range(60)])
        run.finish(figures=[])
    return path


def _bench_folder(path: Path) -> Path:
    """A bench run folder holding the committed benchmarks.json."""
    data = json.loads((ROOT / "results/bench/benchmarks.json").read_text(encoding="utf-8"))
    with RunFolder(path, "bench").open(command=["hovercraft-mc", "bench", "--out", str(path)]) as run:
        run.write_json("benchmarks.json", data)
        run.finish(figures=None)
    return path


@pytest.fixture(scope="module")
def folders(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    made = tmp_path_factory.mktemp("kinds")
    found = {k: ROOT / v for k, v in COMMITTED.items()}
    found["simulate"] = _simulate_folder(made / "simulate")
    found["bench"] = _bench_folder(made / "bench")
    return found


def test_every_kind_is_covered(folders: dict[str, Path]) -> None:
    assert sorted(folders) == sorted(KINDS)
    assert {k: load_run(p).kind for k, p in folders.items()} == {k: k for k in folders}


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_each_kind_renders_self_contained(folders: dict[str, Path], kind: str) -> None:
    folder = folders[kind]
    text = render_report([folder])
    page = Page(text)
    assert page.title == f"hovercraft-mc report: {kind}: {folder}"
    # every figure embedded, byte for byte, and nothing fetched from anywhere
    images = page.of("img")
    pngs = _own_pngs(folder)
    assert [a["alt"] for a in images] == [str(p.relative_to(folder)) for p in pngs] or sorted(
        a["alt"] for a in images
    ) == sorted(str(p.relative_to(folder)) for p in pngs)
    by_name = {a["alt"]: a["src"] for a in images}
    for p in pngs:
        src = by_name[str(p.relative_to(folder))]
        assert src.startswith("data:image/png;base64,")
        assert base64.b64decode(src.split(",", 1)[1]) == p.read_bytes()
    assert all(a["href"].startswith("#") for a in page.of("a"))
    assert not page.of("script") and not page.of("link") and not page.of("iframe")
    assert len(page.verdict_cells) == 1 and page.verdict_cells[0]
    assert html.escape(str(folder)) in text


def test_sweep_tables_carry_their_intervals() -> None:
    text = render_report([ROOT / "results/radius"])
    with open(ROOT / "results/radius/summary.csv", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        for q in ("p50", "p90"):
            v, lo, hi = (float(r[f"ultimate_{q}{s}"]) for s in ("", "_ci_low", "_ci_high"))
            assert f'<td class="num">{v:.4g} [{lo:.4g}, {hi:.4g}]</td>' in text
        v, lo, hi = (float(r[c]) for c in ("converged_frac", "converged_ci_low", "converged_ci_high"))
        assert f"{v:.4g} [{lo:.4g}, {hi:.4g}]" in text
    assert "ultimate_p50 [interval]" in text and ">ultimate_p50_ci_low<" not in text


def test_theorem6_verdicts_rules_and_sensitivity() -> None:
    claims = json.loads((ROOT / "results/theorem6/theorem6.json").read_text(encoding="utf-8"))["claims"]
    cells = Page(render_report([ROOT / "results/theorem6"])).verdict_cells[0]
    rows = [cells[i : i + 5] for i in range(0, len(cells), 5)]
    assert len(rows) == len(claims) == 7
    for (num, c), (name, label, key, rule, sens) in zip(claims.items(), rows, strict=True):
        assert name == f"{num}. {c['title']}"
        assert (label, key, rule) == (c["label"], " ".join(c["key"].split()), " ".join(c["rule"].split()))
        assert sens.startswith("fragile" if c["fragile"] else "robust")


def test_several_folders_one_page_with_contents(folders: dict[str, Path]) -> None:
    chosen = [folders["sweep"], folders["tune"], folders["bench"]]
    page = Page(render_report(chosen))
    assert page.title == "hovercraft-mc report: 3 runs"
    sections = [a["id"] for a in page.of("section")]
    assert sections == ["run-0", "run-1", "run-2"]
    assert [a["href"] for a in page.of("a")] == [f"#{s}" for s in sections]
    assert len(page.verdict_cells) == 3


def test_radius_report_size_and_reproduce_line() -> None:
    text = render_report([ROOT / "results/radius"])
    assert len(text.encode("utf-8")) <= 5_000_000
    # the command meta.json records: results/reproduce.sh's line for this folder
    expected = shlex.join(["hovercraft-mc", "sweep", "studies/radius.toml", "--out", "results/radius", "--force"])
    assert f"run {expected}\n" in (ROOT / "results/reproduce.sh").read_text()
    assert f'<pre class="command">{expected}</pre>' in html.unescape(text)


def test_a_folder_without_a_recorded_command_is_rebuilt_from_its_study(tmp_path: Path) -> None:
    folder = tmp_path / "radius"
    shutil.copytree(ROOT / "results/radius", folder)
    meta = json.loads((folder / "meta.json").read_text())
    del meta["command"]
    (folder / "meta.json").write_text(json.dumps(meta))
    expected = shlex.join(["hovercraft-mc", "sweep", str(folder / "study.toml"), "--out", "NEW_DIR"])
    assert f'<pre class="command">{expected}</pre>' in html.unescape(render_report([folder]))


@pytest.mark.filterwarnings("ignore:cell 0")
def test_recorded_command_warnings_and_escaping(tmp_path: Path) -> None:
    argv = ["hovercraft-mc", "simulate", "--out", str(tmp_path / "s p"), "--noise", "0.1"]
    with RunFolder(tmp_path / "s p", "simulate").open(command=argv) as run:
        # as a run shows a warning (pytest records warn() itself, so the hook is called directly)
        warnings.showwarning("cell 0: <b>not D-feasible</b> & more", UserWarning, __file__, 1)
        run.write_csv("trajectory.csv", ["t", "x"], [[0.0, 1.0]])
        run.finish(figures=[])
    text = render_report([tmp_path / "s p"])
    assert f'<pre class="command">{shlex.join(argv)}</pre>' in html.unescape(text)
    assert "<li>cell 0: &lt;b&gt;not D-feasible&lt;/b&gt; &amp; more</li>" in text
    assert "<b>not D-feasible</b>" not in text


def test_bad_inputs_are_one_line(tmp_path: Path) -> None:
    with pytest.raises(ReportError, match="no run folder given"):
        render_report([])
    with pytest.raises(RunFolderError, match="no such folder"):
        render_report([tmp_path / "missing"])
    (tmp_path / "empty").mkdir()
    with pytest.raises(RunFolderError, match="meta.json: no such file"):
        render_report([tmp_path / "empty"])
    out = tmp_path / "r.html"
    write_html_report(out, "<html></html>")
    with pytest.raises(ReportError, match=r"exists; allowed is a new file, or --force"):
        write_html_report(out, "<html>2</html>")
    write_html_report(out, "<html>2</html>", force=True)
    assert out.read_text(encoding="utf-8") == "<html>2</html>"
    with pytest.raises(ReportError, match="is a folder"):
        write_html_report(tmp_path, "x")
