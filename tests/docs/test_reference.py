"""The generated reference pages of the documentation site cannot drift from the code: every
option of every command (as ``--help`` prints it) and every key of every study-file table (as
the schema's dataclasses and key tables define it) appears on the page the build generates,
written by the same function the mkdocs hook calls (``docs/hooks/reference.py``)."""

from __future__ import annotations

import argparse
import importlib.util
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _hook():
    spec = importlib.util.spec_from_file_location("docs_reference_hook", ROOT / "docs" / "hooks" / "reference.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


HOOK = _hook()


def _parsers() -> dict[str, argparse.ArgumentParser]:
    """Command path ('sweep', 'plot compare') -> its parser, walked from the top-level parser."""
    from hovercraft_jax.cli import build_parser

    out: dict[str, argparse.ArgumentParser] = {}

    def walk(prefix: str, parser: argparse.ArgumentParser) -> None:
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for name, sub in action.choices.items():
                    out[f"{prefix} {name}".strip()] = sub
                    walk(f"{prefix} {name}", sub)

    walk("", build_parser(None))
    return out


PARSERS = _parsers()


@pytest.fixture(scope="module")
def cli_page() -> str:
    return HOOK.cli_page()


def _section(page: str, title: str) -> str:
    """The text of the section headed exactly ``title`` (up to the next heading of any level)."""
    start = page.index(f" `{title}`\n")
    nxt = re.search(r"\n#+ ", page[start + 1 :])
    return page[start : start + 1 + nxt.start()] if nxt else page[start:]


def test_every_command_has_a_section_with_every_option_its_help_prints(cli_page):
    assert {"sweep", "check-theorem6", "worst-case", "tail", "tune", "replay", "calibrate"} <= set(PARSERS)
    missing = []
    for path, parser in PARSERS.items():
        section = _section(cli_page, f"hovercraft-mc {path}")
        # the options as --help prints them: read from the help text, not from the parser's actions
        printed = set(re.findall(r"(?<![\w-])(--[a-z0-9][a-z0-9-]*)", parser.format_help())) - {"--help"}
        missing += [
            f"{path} {opt}" for opt in sorted(printed) if f"`{opt}" not in section and f", {opt}" not in section
        ]
    assert missing == []


def test_every_positional_argument_and_its_help_appear(cli_page):
    sweep = _section(cli_page, "hovercraft-mc sweep")
    assert "| `STUDY.toml` |" in sweep and "study file" in sweep
    # a help text with a literal percent sign is expanded as --help prints it, not left as %%
    assert "%%" not in cli_page


def _table_keys(page: str, heading: str) -> set[str]:
    """The backticked first cells of the tables in the section headed ``heading`` (any level),
    up to the next heading of the same or a higher level."""
    m = re.search(rf"^(#+) `{re.escape(heading)}`\n", page, flags=re.M)
    assert m, heading
    level = len(m.group(1))
    rest = page[m.end() :]
    end = re.search(rf"^#{{1,{level}}} ", rest, flags=re.M)
    body = rest[: end.start()] if end else rest
    return set(re.findall(r"^\| `([^`]+)` \|", body, flags=re.M))


@pytest.fixture(scope="module")
def study_page() -> str:
    return HOOK.study_file_page()


def test_every_study_and_figure_key_is_in_its_table(study_page):
    from hovercraft_jax.study.schema import FIGURE_KEYS, STUDY_KEYS

    assert _table_keys(study_page, "[study]") == set(STUDY_KEYS)
    assert _table_keys(study_page, "[figures]") == set(FIGURE_KEYS)


def test_every_scenario_key_is_in_the_scenario_section(study_page):
    from hovercraft_jax.study.schema import PARAMETERS

    keys = _table_keys(study_page, "[scenario]")
    assert set(PARAMETERS) <= keys
    # besides the fixed keys, only families named by a pattern (controller_gains.NAME, ...)
    assert all(k.endswith(".NAME") for k in keys - set(PARAMETERS))


def test_every_analysis_table_key_is_in_its_table(study_page):
    from hovercraft_jax.analyses.sensitivity.options import SENSITIVITY_KEYS
    from hovercraft_jax.analyses.tune.options import TUNE_KEYS
    from hovercraft_jax.analyses.worstcase.options import WORSTCASE_KEYS
    from hovercraft_jax.study.schema import ANALYSIS_TABLES

    expected = {"worstcase": WORSTCASE_KEYS, "tune": TUNE_KEYS, "sensitivity": SENSITIVITY_KEYS}
    assert set(expected) == set(ANALYSIS_TABLES)
    for table, keys in expected.items():
        assert _table_keys(study_page, f"[{table}]") == set(keys), table


def test_allowed_text_is_the_validators(study_page):
    """The 'allowed' cell is what a bad value's one-line error prints."""
    from hovercraft_jax.study import StudyError, parse_study

    with pytest.raises(StudyError) as err:
        parse_study({"study": {"vehicles": -3}}, "s.toml")
    allowed = str(err.value).split("allowed is ", 1)[1].split(";")[0].strip()
    row = next(line for line in study_page.splitlines() if line.startswith("| `vehicles` |"))
    assert HOOK.cell(allowed) in row


def test_outputs_page_lists_every_summary_column_and_every_committed_csv_header():
    from hovercraft_jax.mc.summary import SUMMARY_COLUMNS

    page = HOOK.outputs_page()
    assert all(f"`{c}`" in page for c in SUMMARY_COLUMNS)
    csvs = [p for p in (ROOT / "results").rglob("*.csv") if "cells" not in p.parts]
    assert csvs
    for p in csvs:
        header = p.read_text(encoding="utf-8").splitlines()[0].replace(",", ", ")
        assert HOOK.cell(header) in page, p


def test_a_markdown_cell_keeps_one_row():
    assert HOOK.cell("a | b\n c <d> *e* [m]") == "a \\| b c &lt;d> \\*e\\* \\[m]"


def test_reports_page_links_each_committed_report(tmp_path):
    (tmp_path / "radius.html").write_text("<html></html>")
    page = HOOK.reports_page(tmp_path)
    assert "[`radius.html`]" in page
    assert "No report" in HOOK.reports_page(tmp_path / "none")
