"""Every command's ``--help`` formats (argparse %-formats each option's help: a lone ``%`` breaks
it, a ``%%`` outside an option's help prints as is) and shows each choice once."""

import argparse
import re

from hovercraft_jax.cli import build_parser


def _parsers(parser: argparse.ArgumentParser, prog: str = "hovercraft-mc") -> dict[str, argparse.ArgumentParser]:
    """Every parser under ``parser`` (sub-commands and their own sub-commands), by command line."""
    found = {prog: parser}
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                found |= _parsers(sub, f"{prog} {name}")
    return found


def test_every_help_formats_without_percent_escapes_or_repeated_choices():
    parsers = _parsers(build_parser())
    assert {"hovercraft-mc worst-case", "hovercraft-mc tune", "hovercraft-mc check-theorem6"} <= set(parsers)
    for prog, p in parsers.items():
        text = p.format_help()  # raises on a bad % in an option's help
        assert "%%" not in text, (prog, text[text.index("%%") - 60 : text.index("%%") + 10])
        for group in re.findall(r"\{([^{}]*)\}", text):
            choices = group.split(",")
            assert len(choices) == len(set(choices)), (prog, group)
    assert "95 % CIs" in parsers["hovercraft-mc tune"].format_help().replace("\n", " ").replace("  ", " ")
    assert "25% of its vehicles" in " ".join(parsers["hovercraft-mc check-theorem6"].format_help().split())
