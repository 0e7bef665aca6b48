"""The one door for a study file (:mod:`hovercraft_jax.analyses.study_file`): every table is
validated by every command that reads the file, the analysis tables by their analysis' own
validator (with a did-you-mean for an unknown key), their quick sub-tables with or without
``--quick``; a file whose tables are valid gives the study :func:`load_study` gives."""

import tomllib
from pathlib import Path

import pytest

from hovercraft_jax.analyses.study_file import TABLE_OPTIONS, load_study_file, read_study_file
from hovercraft_jax.analyses.tune.options import TuneOptions
from hovercraft_jax.analyses.worstcase.options import WorstCaseOptions
from hovercraft_jax.study.parse import load_study, parse_study, quick_applies
from hovercraft_jax.study.schema import ANALYSIS_TABLES, StudyError

STUDIES = Path(__file__).resolve().parents[2] / "studies"

STUDY = """
[study]
name = "door"
vehicles = 4
duration = 2.0
transient = 1.0

[scenario]
reference.radius = 2.0

[sweep]
"gains.k" = [1.0, 2.0]
"""


def _write(tmp_path, tables):
    """``door.toml``: the study and ``tables`` (top-level keys before the study's first table)."""
    path = tmp_path / "door.toml"
    path.write_text(STUDY + tables if tables.startswith("[") or not tables else tables + STUDY)
    return path


def _refused(path, **kwargs):
    with pytest.raises(StudyError) as exc:
        load_study_file(path, **kwargs)
    return str(exc.value)


@pytest.mark.parametrize(
    ("tables", "message"),
    [
        ("[tune]\nbudgett = 3\n", "tune.budgett = 3: unknown key; did you mean 'tune.budget'?"),
        ("[worstcase]\npopul = 3\n", "worstcase.popul = 3: unknown key; did you mean 'worstcase.population'?"),
        (
            "[worstcase]\nzzz = 1\n",
            "worstcase.zzz = 1: unknown key; allowed keys: bound, cells, elite_frac, f_max, f_min, generations, "
            "grad_lr, grad_starts, grad_steps, method, ...",
        ),
        (
            "[tune]\nbudget = 5\n[tune.quick]\nbugdet = 2\n",
            "tune.quick.bugdet = 2: unknown key; did you mean 'tune.quick.budget'?",
        ),
        ("[worstcase]\npopulation = 1\n", "worstcase.population = 1: allowed is an integer >= 2"),
        ("[worstcase.quick]\ngenerations = 0\n", "worstcase.quick.generations = 0: allowed is an integer >= 1"),
        (
            "[tune]\nbounds.lamda = [1, 2]\n",
            "tune.bounds.lamda = [1, 2]: unknown gain; allowed is one of 'lam', 'k', 'lam_theta', 'eps', 'eps_theta'",
        ),
        ("tune = 3\n", "tune = 3: allowed is a table ([tune])"),
        ("[worstcase]\nquick = 3\n", "worstcase.quick = 3: allowed is a table ([worstcase.quick])"),
        # the options with the quick sub-table applied are checked without --quick too
        (
            "[worstcase]\nf_min = 0.3\n[worstcase.quick]\nf_max = 0.2\n",
            "worstcase.quick.f_max = 0.2: allowed is a number >= f_min = 0.3",
        ),
        (
            "[tune]\ngains = ['lam', 'k']\nbounds.lam = [1, 2]\n[tune.quick]\ngains = ['k']\n",
            "tune.bounds.lam = [1.0, 2.0]: allowed is a bound on a tuned gain (tune.quick.gains = ['k'])",
        ),
    ],
)
def test_every_analysis_table_is_validated_for_a_command_that_runs_none(tmp_path, tables, message):
    path = _write(tmp_path, tables)
    if "unknown key" in message:
        assert load_study(path).analysis_tables  # the study layer alone leaves the analysis tables' keys be
    text = _refused(path)
    assert text == f"{path}: {message}"


@pytest.mark.parametrize("analysis", ["tune", "worstcase"])
def test_the_command_of_one_table_validates_the_other(tmp_path, analysis):
    other = {"tune": "[worstcase]\npopul = 3\n", "worstcase": "[tune]\nbudgett = 3\n"}[analysis]
    path = _write(tmp_path, other)
    with pytest.raises(StudyError, match="unknown key; did you mean"):
        read_study_file(path, analysis=analysis)


def test_quick_applies_the_command_tables_and_the_study_quick_as_before(tmp_path):
    path = _write(
        tmp_path, "[tune]\ngains = ['lam']\nbudget = 9\n[tune.quick]\nbudget = 2\n[worstcase.quick]\npopulation = 4\n"
    )
    quick = read_study_file(path, quick=True, analysis="tune")
    # [tune.quick] alone is tune's quick variant: the study runs in full; [worstcase.quick] is not applied
    assert quick.tune.budget == 2 and quick.worstcase == WorstCaseOptions() and quick.study == load_study(path)
    assert read_study_file(path, analysis="tune").tune.budget == 9
    assert read_study_file(path, quick=True, analysis="worstcase").worstcase.population == 4
    # a command that runs no analysis table: --quick needs the study's [quick] table
    assert "--quick: the study has no [quick] table" in _refused(path, quick=True)
    with pytest.raises(ValueError, match="analysis = 'sweep': allowed is None or one of 'tune', 'worstcase'"):
        read_study_file(path, analysis="sweep")


def test_a_swept_tuned_gain_is_refused_by_tune_alone(tmp_path):
    # no [tune] table: tune would tune every gain, gains.k among them, which the study sweeps
    path = _write(tmp_path, "")
    assert load_study_file(path) == load_study(path)
    with pytest.raises(StudyError, match=r"door.toml: tune.gains = \[.*\]: 'gains.k' is a swept axis"):
        read_study_file(path, analysis="tune")


def test_the_table_validators_are_those_of_every_analysis_table():
    assert sorted(TABLE_OPTIONS) == sorted(ANALYSIS_TABLES)
    assert TABLE_OPTIONS["tune"]("f", {}) == TuneOptions() and TABLE_OPTIONS["worstcase"]("f", {}) == WorstCaseOptions()


@pytest.mark.parametrize("name", ["experiment", "radius", "tune_pareto", "worstcase", "worstcase_nonoise"])
def test_committed_studies_load_as_before(name):
    """The committed studies with analysis tables: the same study as :func:`load_study` (with and
    without ``--quick``), and for each analysis command the options its own validator gives for the
    file's table (the quick sub-table applied only for that command) and the study with the quick
    variant :func:`quick_applies` chooses."""
    path = STUDIES / f"{name}.toml"
    data = tomllib.loads(path.read_text())
    for quick in (False, True):
        assert load_study_file(path, quick=quick) == load_study(path, quick=quick)
        for analysis, validate in TABLE_OPTIONS.items():
            sf = read_study_file(path, quick=quick, analysis=analysis)
            assert getattr(sf, analysis) == validate(str(path), data.get(analysis, {}), quick=quick)
            other = next(a for a in TABLE_OPTIONS if a != analysis)
            assert getattr(sf, other) == validate_other(other, path, data)
            assert sf.study == parse_study(data, str(path), quick=quick_applies(data, quick, analysis))


def validate_other(name, path, data):
    """The options of the table a command does not run: never its quick sub-table."""
    return TABLE_OPTIONS[name](str(path), data.get(name, {}), quick=False)
