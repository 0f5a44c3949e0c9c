"""Velocity limits are part of S: read, overridden, checked by verification, and bound the duration.

The limits come from the URDF's ``<limit velocity>`` (Pinocchio's
``model.velocityLimit``, read here directly) or the task's
``[limits] velocity_deg_s``. Against a limit tight enough to bind on one joint
of the planar 3R plan (planned without it): certification's refusal names
the shortest duration, checked against a hand computation from the
trajectory; the
executor's run of the same trajectory has a ``velocity`` event, checked
against the velocities recomputed from the run's postures; without the tight
limit (the URDF's 2 rad/s) the same trajectory has none.
"""

from __future__ import annotations

import math
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from conftest import ROOT, TASKS, executor_run, hand_ratios, wrap

import ftp
from ftp.certification import refuse_too_fast
from ftp.execution.recovery import recover_planned
from ftp.execution.velocity import DurationTooShort, check_duration
from ftp.execution.verification import verify_trajectory
from ftp.pipeline import PlanOptions, plan_task
from ftp.task import PLACEHOLDER_DURATION

URDF = ROOT / "robots" / "planar3r.urdf"


@pytest.fixture(scope="module")
def tight_limit(planar_plan: ftp.Plan) -> np.ndarray:
    """Limits [rad/s] at which the plan's third joint needs twice its limit and the others 1/4.

    So the shortest duration is twice the task's, bound by the third joint.
    """
    chords = (
        np.abs(wrap(np.diff(planar_plan.trajectory, axis=0))) / np.diff(planar_plan.times)[:, None]
    )
    fastest = chords.max(axis=0)  # [rad/s]
    return np.array([4.0 * fastest[0], 4.0 * fastest[1], 0.5 * fastest[2]])


@pytest.fixture(scope="module")
def loose_problem(planar_task: ftp.Task, tight_limit: np.ndarray) -> ftp.PlanningProblem:
    """The same task with every joint's limit at 80 times the plan's fastest chord on any joint."""
    loose = np.full(3, 20.0 * tight_limit.max())
    return ftp.PlanningProblem.from_task(replace(planar_task, velocity_limit=loose))


@pytest.fixture(scope="module")
def tight_problem(planar_task: ftp.Task, tight_limit: np.ndarray) -> ftp.PlanningProblem:
    return ftp.PlanningProblem.from_task(replace(planar_task, velocity_limit=tight_limit))


def test_the_arm_reads_the_urdf_velocity_limits_and_zero_means_none(
    planar_task: ftp.Task,
) -> None:
    shipped = pin.buildModelFromUrdf(str(URDF))
    assert np.all(shipped.velocityLimit == 0.0)  # the planar URDF's velocity="0": none
    assert np.all(planar_task.build_arm().velocity_limit == np.inf)
    text = URDF.read_text().replace('effort="10" velocity="0"', 'effort="10" velocity="2"')
    text = text.replace('effort="10" velocity="2"', 'effort="10" velocity="3.5"', 1)
    model = pin.buildModelFromXML(text)
    arm = planar_task.build_arm(text)
    np.testing.assert_array_equal(arm.velocity_limit, model.velocityLimit)
    np.testing.assert_array_equal(arm.velocity_limit, [3.5, 2.0, 2.0])  # [rad/s]


def test_the_task_overrides_the_limits_one_for_all_or_one_per_joint(tmp_path: Path) -> None:
    base = (TASKS / "planar3r_paredis.toml").read_text().replace("../robots", str(ROOT / "robots"))
    for line, expected_deg_s in [
        ("velocity_deg_s = 45.0", [45.0, 45.0, 45.0]),
        ("velocity_deg_s = [10, 20, 30]", [10.0, 20.0, 30.0]),
    ]:
        path = tmp_path / "task.toml"
        path.write_text(base.replace("[limits]", f"[limits]\n{line}", 1))
        robot = ftp.load_task(path).build_robot()
        np.testing.assert_allclose(robot.velocity_limit, np.deg2rad(expected_deg_s), rtol=1e-15)
    robot = ftp.load_task(TASKS / "planar3r_paredis.toml").build_robot()
    assert np.all(robot.velocity_limit == np.inf)  # the URDF's velocity="0": none


def test_a_too_short_duration_is_refused_with_the_shortest_duration(
    planar_plan: ftp.Plan, tight_problem: ftp.PlanningProblem
) -> None:
    ratios = hand_ratios(
        planar_plan.times, planar_plan.trajectory, tight_problem.robot.velocity_limit
    )
    shortest = planar_plan.problem.task.duration * ratios.max()
    assert np.argmax(ratios.max(axis=0)) == 2  # the third joint binds
    assert shortest == pytest.approx(2.0 * planar_plan.problem.task.duration, rel=1e-12)
    # the unlimited planner's trajectory, as certification refuses it (a planner that
    # models the limits refuses its over-limit steps: tests/test_velocity_planner.py)
    with pytest.raises(DurationTooShort) as info:
        refuse_too_fast(tight_problem, planar_plan.times, planar_plan.trajectory)
    message = str(info.value)
    needed = float(re.search(r"needs ([0-9.e+-]+) s at least", message).group(1))
    assert needed == pytest.approx(shortest, rel=1e-5), message
    assert tight_problem.robot.joint_names[2] in message
    # non-vacuity: at twice the tight limits the same plan is not refused
    check_duration(
        planar_plan.times,
        planar_plan.trajectory,
        2.5 * tight_problem.robot.velocity_limit,
        planar_plan.problem.robot.joint_names,
    )


def test_verification_reports_a_velocity_event_on_a_trajectory_that_breaks_the_limit(
    planar_plan: ftp.Plan, loose_problem: ftp.PlanningProblem, tight_problem: ftp.PlanningProblem
) -> None:
    instants = planar_plan.times[[50, 120]]
    check = verify_trajectory(tight_problem, planar_plan.times, planar_plan.trajectory, instants)
    event = check.nominal_event
    assert event is not None and event.kind == "velocity", event
    run = executor_run(tight_problem, planar_plan.times, planar_plan.trajectory, None)
    limit = tight_problem.robot.velocity_limit
    ratios = hand_ratios(run.times, run.postures[0], limit)
    first = int(np.argmax(ratios.max(axis=1) > 1.0))
    assert event.time == run.times[first]
    name = tight_problem.robot.joint_names[2]
    shown = re.search(rf"{name} \|theta_dot\| [0-9.]+ deg/s = ([0-9.]+) x its limit", event.detail)
    assert shown is not None, event.detail
    assert float(shown.group(1)) == pytest.approx(ratios[first, 2], rel=1e-3)
    velocity = check.summary()["velocity"]
    assert velocity["nominal"]["max_ratio"] == pytest.approx(ratios.max(), abs=1e-6)
    assert velocity["nominal"]["max_ratio"] > 1.0
    # non-vacuity: the same trajectory at looser limits has no velocity event
    loose = verify_trajectory(loose_problem, planar_plan.times, planar_plan.trajectory, instants)
    assert "velocity" not in loose.event_kinds
    summary = loose.summary()["velocity"]
    loose_limit = loose_problem.robot.velocity_limit
    assert summary["limits_deg_s"] == {
        n: round(math.degrees(v), 6) for n, v in zip(loose.joint_names, loose_limit, strict=True)
    }
    assert summary["nominal"]["max_ratio"] < 1.0
    nominal = hand_ratios(run.times, run.postures[0], loose_limit)
    assert summary["nominal"]["max_ratio"] == pytest.approx(nominal.max(), abs=1e-6)
    # after failure: each joint's largest ratio over the failure runs, from their instant on
    largest = np.zeros(3)
    for j in range(3):
        for t in instants:
            after = recover_planned(
                loose_problem, planar_plan.times, planar_plan.trajectory, j, float(t)
            )
            r = hand_ratios(after.times, after.postures, loose_limit)
            largest = np.maximum(largest, r[after.times[:-1] >= t].max(axis=0))
    for i, name in enumerate(loose.joint_names):
        assert summary["after_failure"]["per_joint"][name] == pytest.approx(largest[i], abs=1e-6)


def test_duration_shortest_plans_at_the_shortest_duration_for_the_trajectory(
    planar_task: ftp.Task,
) -> None:
    # the planar task at P = 40 and 1 deg (T*'s rule, not a shipped figure), its limits
    # by tight_limit's rule on the plan of that task
    small = replace(planar_task, steps=40, settings=planar_task.settings.updated(spacing_deg=1.0))
    planar_plan = ftp.solve(ftp.PlanningProblem.from_task(small))
    assert planar_plan.trajectory is not None
    chords = (
        np.abs(wrap(np.diff(planar_plan.trajectory, axis=0))) / np.diff(planar_plan.times)[:, None]
    )
    fastest = chords.max(axis=0)  # [rad/s]
    tight_limit = np.array([4.0 * fastest[0], 4.0 * fastest[1], 0.5 * fastest[2]])
    document = dict(planar_task.document or {})
    document["task"] = {**document["task"], "duration": "shortest", "steps": 40}
    document["planner"] = {**document.get("planner", {}), "spacing_deg": 1.0}
    task = replace(
        small,
        path=replace(planar_task.path, duration=PLACEHOLDER_DURATION),
        duration_shortest=True,
        velocity_limit=tight_limit,
        document=document,
    )
    outcome = plan_task(task, PlanOptions(certify=False))
    planned = outcome.plan.problem.task
    ratios = hand_ratios(planar_plan.times, planar_plan.trajectory, tight_limit)
    expected = math.ceil(planar_task.duration * ratios.max() * 1000.0 - 1e-6) / 1000.0
    # at least T* of the trajectory planned without the limits (the limits only take
    # postures away), and T* itself when it works
    assert planned.duration >= expected - 1e-12
    assert not planned.duration_shortest
    assert planned.document is not None and planned.document["task"]["duration"] == planned.duration
    trajectory = outcome.plan.trajectory
    assert trajectory is not None
    at_shortest = hand_ratios(outcome.plan.times, trajectory, tight_limit)
    assert at_shortest.max() <= 1.0 + 1e-9
    if planned.duration == pytest.approx(expected, abs=1e-12):
        assert at_shortest.max() > 0.999  # and no longer than it needs to be
    else:  # T* did not work: no trajectory there, or one that needs longer
        at_expected = replace(outcome.plan.problem.task, path=replace(task.path, duration=expected))
        attempt = ftp.solve(ftp.PlanningProblem.from_task(at_expected), refine=False)
        assert (
            not attempt.found
            or hand_ratios(attempt.times, attempt.trajectory, tight_limit).max() > 1.0 + 1e-9
        )


def test_duration_shortest_is_read_from_the_task_file(tmp_path: Path) -> None:
    base = (TASKS / "planar3r_paredis.toml").read_text().replace("../robots", str(ROOT / "robots"))
    path = tmp_path / "task.toml"
    path.write_text(re.sub(r"duration = 10\.0", 'duration = "shortest"', base, count=1))
    task = ftp.load_task(path)
    assert task.duration_shortest and task.duration == PLACEHOLDER_DURATION
