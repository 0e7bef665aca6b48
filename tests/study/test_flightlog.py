"""Flight-log reading: the rules of study.flightlog, each with the row it names."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hovercraft_jax.study.flightlog import (
    MAX_MEDIAN_YAW_RATE,
    YAW_BASELINE,
    LogError,
    commands_of_forces,
    log_text,
    median_yaw_rate,
    parse_log,
)


def _log(n: int = 400, Ts: float = 0.04) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.arange(n) * Ts
    theta = 0.05 * t  # reaches past pi: wrapped in the file, unwrapped on reading
    pose = np.stack([np.cos(t), np.sin(t), np.angle(np.exp(1j * 3 * theta))], axis=1)
    cmd = np.stack([np.arange(n) % 3 - 1, -(np.arange(n) % 2)], axis=1)
    return t, pose, cmd


def test_round_trip_unwraps_heading_and_keeps_commands() -> None:
    t, pose, cmd = _log()
    log = parse_log(log_text(t, pose, cmd), "a.csv")
    assert log.Ts == pytest.approx(0.04, rel=1e-12)
    assert log.segments == ((0, 400),)
    np.testing.assert_array_equal(log.pose[:, :2], pose[:, :2])
    np.testing.assert_allclose(log.pose[:, 2], 3 * 0.05 * t, atol=1e-12)  # the unwrapped heading
    np.testing.assert_array_equal(log.commands, cmd)
    assert log.duration == pytest.approx(16.0)


def test_dropped_frames_split_the_log_and_jitter_within_10_percent_is_accepted() -> None:
    t, pose, cmd = _log()
    t = t.copy()
    t[1:] += 0.001 * (np.arange(1, 400) % 2)  # steps of 0.041 / 0.039 s: within 10 %
    keep = np.r_[0:150, 152:400]  # two frames dropped
    log = parse_log(log_text(t[keep], pose[keep], cmd[keep]), "a.csv")
    assert log.segments == ((0, 150), (150, 398))


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda L: L.__setitem__(0, "t,x,y,theta,cs"), "a.csv: row 1: column 'cp' is missing"),
        (lambda L: L.__setitem__(5, L[5].replace(",1\n", ",2\n").rsplit(",", 1)[0] + ",2"), "a.csv: row 6: cp = 2"),
        (lambda L: L.__setitem__(7, "nan" + L[7][L[7].index(",") :]), "a.csv: row 8: t = 'nan'"),
        (lambda L: L.__setitem__(9, L[9].split(",")[0] + ",x,0,0,0,0"), "a.csv: row 10: x = 'x'"),
        (lambda L: L.__setitem__(12, L[11]), "a.csv: row 13: t = "),
    ],
)
def test_bad_rows_are_named(edit: object, message: str) -> None:
    t, pose, cmd = _log()
    lines = log_text(t, pose, cmd).splitlines()
    edit(lines)  # type: ignore[operator]
    with pytest.raises(LogError) as err:
        parse_log("\n".join(lines) + "\n", "a.csv")
    assert str(err.value).startswith(message)
    assert "\n" not in str(err.value)


def test_a_step_shorter_than_the_period_and_a_short_log_are_refused() -> None:
    t, pose, cmd = _log()
    t2 = t.copy()
    t2[50:] -= 0.02  # one step of 0.02 s on a 0.04 s grid
    with pytest.raises(LogError, match=r"row 52: t = 1.98: .*uniform grid"):
        parse_log(log_text(t2, pose, cmd), "a.csv")
    with pytest.raises(LogError, match=r"row 201: 8 s of log .* at least 10 s"):
        parse_log(log_text(t[:200], pose[:200], cmd[:200]), "a.csv")


def test_commands_of_forces_are_the_signs() -> None:
    np.testing.assert_array_equal(commands_of_forces([0.4, -0.3, 0.0], [0.0, 0.4, -0.4]), [[1, 0], [-1, 1], [0, -1]])


EIGHT = Path(__file__).resolve().parents[2] / "studies" / "logs" / "eight.csv"


def _with_heading(theta_of, name: str) -> str:
    """The text of ``studies/logs/eight.csv`` with its heading column replaced by ``theta_of(theta)``."""
    log = parse_log(EIGHT.read_text(), "eight.csv")
    pose = log.pose.copy()
    pose[:, 2] = theta_of(pose[:, 2])
    return log_text(log.t, pose, log.commands)


@pytest.mark.parametrize(
    ("name", "theta_of"),
    [
        ("unwrapped", lambda th: th),  # the committed file: radians, beyond -pi (it turns -4.08 rad)
        ("wrapped", lambda th: np.angle(np.exp(1j * th))),  # radians in (-pi, pi]
    ],
)
def test_a_heading_in_radians_is_accepted_wrapped_or_not(name: str, theta_of: object) -> None:
    log = parse_log(_with_heading(theta_of, name), f"{name}.csv")
    assert abs(float(np.min(log.pose[:, 2]))) > np.pi  # read back unwrapped either way
    rate = median_yaw_rate(log)
    assert 0.1 < rate < MAX_MEDIAN_YAW_RATE / 5  # the figure-eight's median yaw rate, 0.35 rad/s


@pytest.mark.parametrize(
    ("name", "theta_of"),
    [
        ("degrees", np.degrees),
        ("degrees-wrapped", lambda th: np.degrees(np.angle(np.exp(1j * th)))),  # to (-180, 180]
    ],
)
def test_a_heading_in_degrees_is_refused_in_one_line(name: str, theta_of: object) -> None:
    with pytest.raises(LogError) as err:
        parse_log(_with_heading(theta_of, name), f"{name}.csv")
    msg = str(err.value)
    assert msg.startswith(f"{name}.csv: theta = ") and "allowed is a heading in radians" in msg and "\n" not in msg
    # near the radian log's rate times 180/pi (unwrapping with period 2 pi shortens the steps above pi)
    rate = float(msg.split("rate of ")[1].split(" rad/s")[0])
    radians = median_yaw_rate(parse_log(EIGHT.read_text(), "e.csv"))
    assert 0.7 * np.degrees(radians) < rate <= np.degrees(radians)


def test_the_yaw_rate_is_taken_over_the_baseline_in_whole_rows() -> None:
    # a heading turning 1 rad/s with alternating +-0.1 rad camera noise: over 12 rows (0.48 s) the
    # noise of the two ends cancels, the median rate is the turn rate
    t = np.arange(400) * 0.04
    theta = t + 0.1 * (-1.0) ** np.arange(400)
    log = parse_log(log_text(t, np.stack([0 * t, 0 * t, theta], axis=1), np.zeros((400, 2))), "a.csv")
    assert YAW_BASELINE == 0.5
    assert median_yaw_rate(log) == pytest.approx(1.0, rel=1e-9)
