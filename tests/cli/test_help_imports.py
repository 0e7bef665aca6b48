"""``hovercraft-mc --help`` and ``--version`` answer without loading JAX or matplotlib: command
discovery reads each command module's ``COMMAND``/``HELP``/``ORDER`` constants from its source,
and only the command being run is imported.  Checked through ``sys.modules`` in a fresh process
(not by a time limit, which would depend on the machine)."""

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

from hovercraft_jax.cli import build_parser, command_table

CLI = Path(__file__).resolve().parents[2] / "hovercraft_jax" / "cli"

_PROBE = """
import json, sys
from hovercraft_jax.cli import main
try:
    code = main({argv!r})
except SystemExit as exc:
    code = exc.code
heavy = sorted(m for m in ("jax", "jaxlib", "matplotlib", "numba", "xarray", "scipy") if m in sys.modules)
print(json.dumps({{"code": code, "heavy": heavy}}))
"""


def _probe(argv: list[str]) -> tuple[dict, str]:
    proc = subprocess.run(
        [sys.executable, "-c", _PROBE.format(argv=argv)], capture_output=True, text=True, timeout=120, check=True
    )
    return json.loads(proc.stdout.strip().splitlines()[-1]), proc.stdout


@pytest.mark.parametrize("argv", [["--help"], ["--version"], []], ids=["help", "version", "no-command"])
def test_help_and_version_load_neither_jax_nor_matplotlib(argv):
    result, out = _probe(argv)
    assert result["heavy"] == [], result
    assert result["code"] == (0 if argv else 2)
    if argv == ["--help"]:
        for c in command_table():  # every command listed, with its help line
            assert c.name in out


def test_the_command_table_is_every_module_with_add_parser():
    """A module with ``add_parser`` and no literal ``COMMAND`` would vanish from the CLI: every
    command module declares its name, and it is the name its parser gets."""
    with_parser = {
        p.stem
        for p in CLI.glob("*.py")
        if any(isinstance(n, ast.FunctionDef) and n.name == "add_parser" for n in ast.parse(p.read_text()).body)
    }
    table = command_table()
    assert {c.module for c in table} == with_parser
    assert [c.order for c in table] == sorted(c.order for c in table)
    full = build_parser()  # every module imported: each parser's name and help are the declared ones
    sub = next(a for a in full._actions if a.dest == "command")
    helps = {a.dest: a.help for a in sub._choices_actions}
    assert {c.name: c.help for c in table} == helps


def test_a_chosen_command_gets_its_full_parser_and_others_only_their_line():
    parser = build_parser(["feasibility", "--radius", "2"])
    sub = next(a for a in parser._actions if a.dest == "command")
    assert any(a.dest == "radius" for a in sub.choices["feasibility"]._actions)
    assert [a.dest for a in sub.choices["sweep"]._actions] == ["help"]
