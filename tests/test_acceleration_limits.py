"""Acceleration limits: read from the task, checked on the executor's runs, and bound the duration.

A URDF gives no acceleration limit; ``[limits] acceleration_deg_s2`` sets one.
The executor holds a velocity per control period, so its accelerations are the
changes of the held velocities over the period: here recomputed by the
second central difference of the run's postures, by loops. Against a limit
below the executor's largest acceleration of the planar 3R plan the run has an
``acceleration`` event and certification reports it; at a limit above every
run's (the lock's tick excepted) it has none. A limit below the trajectory's
own second differences refuses the duration, the message checked against
:math:`T_a = T \\sqrt{\\max |\\ddot\\theta| / a}` computed by hand.
"""

from __future__ import annotations

import math
import re
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, SHIPPED, executor_run, wrap
from hypothesis import given, settings
from hypothesis import strategies as st

import ftp
from ftp.certification import certify
from ftp.exceptions import TaskFileError
from ftp.execution.control import Failure
from ftp.execution.velocity import DurationTooShort, check_duration
from ftp.execution.verification import verify_trajectory
from ftp.pipeline import PlanOptions, plan_task
from ftp.tables import MAX_MAGNITUDE
from ftp.task import PLACEHOLDER_DURATION, parse_task

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

FIELD = "limits.acceleration_deg_s2"


def hand_accelerations(times: np.ndarray, postures: np.ndarray) -> np.ndarray:
    """Second central differences (K - 2, n) [rad/s^2] at the inner ticks, by loops.

    ``(q[k+1] - q[k]) / h_k - (q[k] - q[k-1]) / h_{k-1}``, over ``(h_{k-1} + h_k) / 2``.
    """
    out = np.zeros((len(times) - 2, postures.shape[1]))
    for k in range(1, len(times) - 1):
        before, after = times[k] - times[k - 1], times[k + 1] - times[k]
        for j in range(postures.shape[1]):
            ahead = math.remainder(postures[k + 1, j] - postures[k, j], math.tau) / after
            behind = math.remainder(postures[k, j] - postures[k - 1, j], math.tau) / before
            out[k - 1, j] = (ahead - behind) / (0.5 * (before + after))
    return out


def document() -> dict:
    """The shipped planar task as a table, its robot file made absolute."""
    data = tomllib.loads(SHIPPED.read_text().replace("../robots", str(ROOT / "robots")))
    return data


def with_limits(table: dict, **limits: object) -> dict:
    return {**table, "limits": {**table.get("limits", {}), **limits}}


@pytest.fixture(scope="module")
def nominal_run(planar_plan: ftp.Plan) -> ftp.execution.control.Execution:
    return executor_run(planar_plan.problem, planar_plan.times, planar_plan.trajectory, None)


@pytest.fixture(scope="module")
def executor_peak(planar_plan: ftp.Plan, nominal_run) -> np.ndarray:
    """The nominal run's largest |theta_ddot| per joint [rad/s^2], by hand."""
    return np.abs(hand_accelerations(nominal_run.times, nominal_run.postures[0])).max(axis=0)


def test_the_task_sets_acceleration_limits_one_for_all_or_one_per_joint(
    planar_task: ftp.Task,
) -> None:
    table = document()
    for value, expected_deg_s2 in [(360.0, [360.0] * 3), ([100, 200, 300], [100.0, 200.0, 300.0])]:
        task = parse_task(with_limits(table, acceleration_deg_s2=value), "task.toml", ROOT)
        robot = task.build_robot(arm=planar_task.build_arm())
        np.testing.assert_allclose(robot.acceleration_limit, np.deg2rad(expected_deg_s2))
    assert np.all(planar_task.build_robot().acceleration_limit == np.inf)  # none by default
    wrong = parse_task(with_limits(table, acceleration_deg_s2=[1, 2]), "task.toml", ROOT)
    with pytest.raises(TaskFileError, match=re.escape(FIELD)):
        wrong.build_robot(arm=planar_task.build_arm())


@settings(max_examples=60, deadline=None)
@given(
    st.one_of(
        st.floats(allow_nan=True, allow_infinity=True),
        st.integers(-(10**6), 10**6),
        st.lists(st.floats(-1e4, 1e4), max_size=4),
        st.text(max_size=5),
        st.booleans(),
    )
)
def test_the_parser_takes_positive_numbers_and_refuses_the_rest(value: object) -> None:
    table = with_limits(document(), acceleration_deg_s2=value)
    values = np.atleast_1d(np.array(value, dtype=object))
    good = (
        not isinstance(value, (str, bool))
        and len(values) > 0
        and all(
            isinstance(v, (int, float))
            and not isinstance(v, bool)
            and math.isfinite(v)
            and 0 < v <= MAX_MAGNITUDE
            for v in values
        )
    )
    if good:
        task = parse_task(table, "task.toml", ROOT)
        assert task.acceleration_limit is not None
        expected = np.deg2rad(np.array(values, dtype=float))
        np.testing.assert_allclose(task.acceleration_limit, expected, rtol=1e-15)
        return
    with pytest.raises(TaskFileError) as info:
        parse_task(table, "task.toml", ROOT)
    message = str(info.value)
    assert FIELD in message, message
    assert re.search("positive|number", message), message


def test_the_accelerations_are_the_second_differences_of_the_executors_postures(
    planar_plan: ftp.Plan, nominal_run
) -> None:
    from ftp.execution.acceleration import held_accelerations

    hand = hand_accelerations(nominal_run.times, nominal_run.postures[0])
    computed = held_accelerations(nominal_run.times, nominal_run.postures[0])
    scale = np.abs(hand).max()
    assert scale > 1.0  # the run accelerates: the comparison can fail
    np.testing.assert_allclose(computed, hand, rtol=0, atol=1e-9 * scale)


def test_a_tight_limit_makes_an_acceleration_event_and_a_loose_one_none(
    planar_plan: ftp.Plan, planar_task: ftp.Task, nominal_run, executor_peak: np.ndarray
) -> None:
    tight = np.array([4.0, 4.0, 0.5]) * executor_peak  # the third joint over its limit
    problem = ftp.PlanningProblem.from_task(replace(planar_task, acceleration_limit=tight))
    instants = planar_plan.times[[50, 120]]
    check = verify_trajectory(problem, planar_plan.times, planar_plan.trajectory, instants)
    event = check.nominal_event
    assert event is not None and event.kind == "acceleration", event
    ratios = np.abs(hand_accelerations(nominal_run.times, nominal_run.postures[0])) / tight
    first = int(np.argmax(ratios.max(axis=1) > 1.0)) + 1  # the tick
    assert event.time == nominal_run.times[first]
    name = problem.robot.joint_names[2]
    shown = re.search(rf"{name} \|theta_ddot\| [0-9.]+ deg/s\^2 = ([0-9.]+) x", event.detail)
    assert shown is not None, event.detail
    assert float(shown.group(1)) == pytest.approx(ratios[first - 1, 2], rel=1e-3)
    summary = check.summary()["acceleration"]
    assert summary["nominal"]["max_ratio"] == pytest.approx(ratios.max(), abs=1e-6)
    assert summary["nominal"]["max_ratio"] == pytest.approx(2.0, abs=1e-6)

    # a limit above every run's acceleration (the lock's tick excepted): no event
    largest = executor_peak.copy()
    steps = np.zeros(3)
    for j in range(3):
        for t in instants:
            run = executor_run(
                problem, planar_plan.times, planar_plan.trajectory, Failure(j, float(t))
            )
            acc = np.abs(hand_accelerations(run.times, run.postures[0]))
            lock = int(np.argmax(run.times >= t))  # the first tick with the joint locked
            after = np.arange(1, len(run.times) - 1) > lock
            largest = np.maximum(largest, acc[after].max(axis=0))
            chords = wrap(np.diff(run.postures[0], axis=0)) / np.diff(run.times)[:, None]
            steps = np.maximum(steps, np.abs(chords[lock] - chords[lock - 1]))
    loose_limit = 1.25 * largest
    loose = ftp.PlanningProblem.from_task(replace(planar_task, acceleration_limit=loose_limit))
    passed = verify_trajectory(loose, planar_plan.times, planar_plan.trajectory, instants)
    assert "acceleration" not in passed.event_kinds, passed.event_lines(3)
    summary = passed.summary()["acceleration"]
    assert summary["nominal"]["max_ratio"] == pytest.approx(
        (executor_peak / loose_limit).max(), abs=1e-6
    )
    assert summary["after_failure"]["max_ratio"] == pytest.approx(1.0 / 1.25, abs=1e-6)
    for i, joint in enumerate(passed.joint_names):
        assert summary["step_at_lock_rad_s"][joint] == pytest.approx(steps[i], abs=1e-6)
    assert steps.max() > 0  # the lock is a step
    # no limit: no acceleration entry, no acceleration check
    unlimited = verify_trajectory(
        planar_plan.problem, planar_plan.times, planar_plan.trajectory, instants
    )
    assert unlimited.summary()["acceleration"] is None
    assert unlimited.event_kinds == passed.event_kinds


def test_certification_reports_the_acceleration_event(planar_task: ftp.Task) -> None:
    """A limit the trajectory's second differences keep but the executor's run does not.

    On the planar task at P = 40 and 1 deg (certification's report, not a shipped figure).
    """
    small = replace(planar_task, steps=40, settings=planar_task.settings.updated(spacing_deg=1.0))
    base = ftp.solve(ftp.PlanningProblem.from_task(small))
    assert base.trajectory is not None
    run = executor_run(base.problem, base.times, base.trajectory, None)
    executor_peak = np.abs(hand_accelerations(run.times, run.postures[0])).max(axis=0)
    planned = np.abs(hand_accelerations(base.times, base.trajectory)).max(axis=0)
    limit = 0.5 * executor_peak
    assert np.all(planned < limit)  # the duration is not refused: the executor's run decides
    problem = ftp.PlanningProblem.from_task(replace(small, acceleration_limit=limit))
    plan = certify(problem, max_rounds=1, instants_per_step=1)
    assert plan.certificate is not None and not plan.certified
    assert "acceleration" in plan.certificate.rounds[0].kinds


def test_a_too_short_duration_names_the_acceleration_limit_and_t_a(
    planar_plan: ftp.Plan,
) -> None:
    times, trajectory = planar_plan.times, planar_plan.trajectory
    duration = float(times[-1])
    second = np.abs(hand_accelerations(times, trajectory)).max(axis=0)  # [rad/s^2]
    limit = np.array([4.0, 4.0, 0.25]) * second  # the third joint needs 4 x: T_a = 2 T
    chords = np.abs(wrap(np.diff(trajectory, axis=0))) / np.diff(times)[:, None]
    velocity = chords.max(axis=0) / 1.5  # T_v = 1.5 T
    names = planar_plan.problem.robot.joint_names
    with pytest.raises(DurationTooShort) as info:
        check_duration(times, trajectory, velocity, names, limit)
    message = str(info.value)
    assert "too short for the acceleration limits" in message, message
    needed = float(re.search(r"needs ([0-9.e+-]+) s at least", message).group(1))
    assert needed == pytest.approx(duration * math.sqrt(4.0), rel=1e-5), message
    assert names[2] in message and "deg/s^2" in message
    assert f"the velocity limits need {1.5 * duration:.6g} s" in message, message
    # the velocity limits bind when they need longer
    with pytest.raises(DurationTooShort, match="too short for the velocity limits"):
        check_duration(times, trajectory, velocity / 2.0, names, limit)  # T_v = 3 T
    # non-vacuity: at limits the trajectory keeps, no refusal
    check_duration(times, trajectory, 2.0 * chords.max(axis=0), names, 1.01 * second)


def test_duration_shortest_takes_the_acceleration_limits_t_a(planar_task: ftp.Task) -> None:
    # the planar task at P = 40 and 1 deg (T_a's rule, not a shipped figure)
    small = replace(planar_task, steps=40, settings=planar_task.settings.updated(spacing_deg=1.0))
    base = ftp.solve(ftp.PlanningProblem.from_task(small))
    assert base.trajectory is not None
    second = np.abs(hand_accelerations(base.times, base.trajectory)).max(axis=0)
    limit = np.array([4.0, 4.0, 0.25]) * second
    table = dict(planar_task.document or {})
    table["task"] = {**table["task"], "duration": "shortest", "steps": 40}
    table["planner"] = {**table.get("planner", {}), "spacing_deg": 1.0}
    task = replace(
        small,
        path=replace(planar_task.path, duration=PLACEHOLDER_DURATION),
        duration_shortest=True,
        acceleration_limit=limit,
        document=table,
    )
    outcome = plan_task(task, PlanOptions(certify=False))
    ratio = (second / limit).max()
    expected = math.ceil(planar_task.duration * math.sqrt(ratio) * 1000.0 - 1e-6) / 1000.0
    assert outcome.plan.problem.task.duration == pytest.approx(expected, abs=1e-9)
    trajectory = outcome.plan.trajectory
    assert trajectory is not None
    at_shortest = np.abs(hand_accelerations(outcome.plan.times, trajectory)) / limit
    assert 0.99 < at_shortest.max() <= 1.0 + 1e-9


def test_the_task_file_key_reads_from_toml(tmp_path: Path) -> None:
    text = SHIPPED.read_text().replace("../robots", str(ROOT / "robots"))
    path = tmp_path / "task.toml"
    path.write_text(text.replace("[limits]", "[limits]\nacceleration_deg_s2 = 90", 1))
    task = ftp.load_task(path)
    assert task.acceleration_limit is not None
    np.testing.assert_allclose(task.acceleration_limit, [math.radians(90.0)])
