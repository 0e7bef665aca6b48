"""Study files: every problem is one StudyError line naming the file, the key, the value and
what is allowed (the CLI's exit-2 cases are in test_reliability.py); nothing is computed."""

import tomllib

import pytest

from hovercraft_jax.study import CellConfig, StudyError, StudySettings, parse_study, to_toml

STUDY = """
[study]
name = "s"
seed = 1
vehicles = 10

[scenario]
noise.level = 0.02

[sweep]
"reference.radius" = [1.0, 2.0]

[quick]
vehicles = 2
"""


def _parse(text, **kw):
    return parse_study(tomllib.loads(text), "s.toml", **kw)


def test_valid_study_resolves_typed_cells():
    study = _parse(STUDY)
    assert isinstance(study.settings, StudySettings) and study.settings.vehicles == 10
    cells = study.cells()
    assert [type(c) for c in cells] == [CellConfig, CellConfig]
    assert [c.reference.radius for c in cells] == [1.0, 2.0] and cells[0].noise.level == 0.02
    assert _parse(STUDY, quick=True).settings.vehicles == 2
    assert _parse(STUDY, overrides={"seed": 7}).settings.seed == 7
    assert study.cell_label(1) == "cell 1 (reference.radius = 2.0)"


def test_resolved_toml_reads_back_as_the_same_study():
    study = _parse(STUDY)
    again = parse_study(tomllib.loads(to_toml(study)), "s.toml")
    assert to_toml(again) == to_toml(study) and again.cells() == study.cells()


@pytest.mark.parametrize(
    ("old", "new", "needles"),
    [
        ("seed = 1", "sede = 1", ["s.toml: study.sede = 1: unknown key; did you mean 'study.seed'?"]),
        ("noise.level = 0.02", "noise.levle = 0.02", ["scenario.noise.levle", "did you mean"]),
        ("vehicles = 10", "vehicles = 0", ["s.toml: study.vehicles = 0: allowed is"]),
        ("noise.level = 0.02", "noise.level = nan", ["scenario.noise.level = nan: must be finite; allowed is"]),
        ("[1.0, 2.0]", "[2.0, 1.0, 3.0]", ["sweep.reference.radius", "strictly monotone"]),
        ("vehicles = 2", "vehicls = 2", ["quick.vehicls", "quick.vehicles"]),
    ],
)
def test_bad_value_is_one_line_naming_key_and_allowed(old, new, needles):
    assert old in STUDY
    with pytest.raises(StudyError) as exc:
        _parse(STUDY.replace(old, new, 1))
    msg = str(exc.value)
    assert "\n" not in msg
    for needle in needles:
        assert needle in msg, (needle, msg)


def test_override_from_the_command_line_is_named():
    with pytest.raises(StudyError, match=r"study.vehicles \(from --vehicles\) = 0"):
        _parse(STUDY, overrides={"vehicles": 0})
