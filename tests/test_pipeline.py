"""The one planning pipeline and the arm apart from its task."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import ftp
from ftp.model.obstacles import Sphere
from ftp.model.task_robot import robot_text
from ftp.pipeline import PlanOptions, build_problem, plan_task
from ftp.planner import structure
from ftp.planner.verdict import StructuralLoss
from ftp.study import point

ROOT = Path(__file__).resolve().parent.parent
TASKS = ROOT / "tasks"

#: A quick version of the paper's planar task (few steps, coarse preimages).
QUICK = PlanOptions(steps=12, spacing_deg=2.0, certify=False)


def test_an_arm_is_shared_by_worlds_that_differ_and_stays_as_built(planar_task: ftp.Task) -> None:
    arm = planar_task.build_arm()
    geometries = len(arm.collision_model.geometryObjects)
    pairs = len(arm.collision_model.collisionPairs)
    ball = Sphere(np.array([0.5, 0.5, 0.0]), 0.1, name="ball")
    bare = replace(planar_task, obstacles=()).build_robot(arm=arm)
    cluttered = replace(planar_task, obstacles=(ball,)).build_robot(arm=arm)
    assert bare.arm is arm and cluttered.arm is arm
    assert len(bare.world.obstacles) == 0 and len(cluttered.world.obstacles) == 1
    assert len(cluttered.world.obstacle_collision_pairs) > 0
    assert bare.world.obstacle_collision_pairs == []
    # the arm's own geometry is untouched: each world adds its obstacles to a copy
    assert len(arm.collision_model.geometryObjects) == geometries
    assert len(arm.collision_model.collisionPairs) == pairs
    assert bare.data is not cluttered.data  # each robot its own Pinocchio data


def test_a_limits_override_is_the_worlds_not_the_arms(planar_task: ftp.Task) -> None:
    arm = planar_task.build_arm()
    lower = np.full(arm.n, -1.0)
    robot = replace(planar_task, lower=lower).build_robot(arm=arm)
    assert np.array_equal(robot.lower, lower)
    assert not np.array_equal(arm.lower, lower)  # non-vacuity: the override did differ
    with pytest.raises(ftp.TaskFileError, match=r"limits\.lower"):
        replace(planar_task, lower=np.zeros(arm.n + 1)).build_robot(arm=arm)


def test_a_plan_on_a_shared_arm_equals_one_on_its_own(planar_task: ftp.Task) -> None:
    shared = plan_task(planar_task, QUICK, arm=planar_task.build_arm()).plan
    own = plan_task(planar_task, QUICK).plan
    assert shared.found and own.found
    assert shared.trajectory is not None and own.trajectory is not None
    assert np.array_equal(shared.trajectory, own.trajectory)


def test_a_worker_builds_each_arm_once(planar_task: ftp.Task, rmms_task: ftp.Task) -> None:
    point._arms.clear()
    first = point.worker_arm(planar_task, None)
    moved = replace(planar_task, obstacles=(Sphere(np.array([1.0, 1.0, 0.0]), 0.1, name="b"),))
    assert point.worker_arm(moved, None) is first  # another placement: the same arm
    other = point.worker_arm(rmms_task, None)
    assert other is not first  # another robot source: another arm
    text = robot_text(planar_task.robot)
    assert point.worker_arm(planar_task, text) is not first  # the URDF text is in the key
    for k in range(point.ARMS_KEPT + 2):  # the store stays bounded
        spec = replace(planar_task.robot, package_dirs=(f"/nonexistent/{k}",))
        point._arms[(spec, None)] = first
        point.worker_arm(replace(planar_task, robot=spec), None)
    assert len(point._arms) == point.ARMS_KEPT
    point._arms.clear()


def test_the_structural_check_runs_once_per_plan(
    planar_task: ftp.Task, monkeypatch: pytest.MonkeyPatch
) -> None:
    calls = []
    real = structure.structural_losses

    def counted(robot: ftp.Robot) -> list[StructuralLoss]:
        calls.append(robot)
        return real(robot)

    monkeypatch.setattr(structure, "structural_losses", counted)
    outcome = plan_task(planar_task, replace(QUICK, certify=True))
    assert outcome.plan.certified
    assert len(calls) == 1
    calls.clear()
    ftp.solve(build_problem(planar_task, QUICK))  # non-vacuity: the counter sees solve's own check
    assert len(calls) == 1


def test_options_apply_to_the_problem_and_validate_themselves(planar_task: ftp.Task) -> None:
    problem = build_problem(planar_task, PlanOptions(steps=7, spacing_deg=3.0))
    assert problem.steps == 7 and problem.settings.spacing_deg == 3.0
    assert build_problem(planar_task).steps == planar_task.steps
    with pytest.raises(ftp.InvalidSetting, match="steps"):
        PlanOptions(steps=2)
    for spacing in (0.0, -1.0, float("nan")):
        with pytest.raises(ftp.InvalidSetting, match="spacing_deg"):
            PlanOptions(spacing_deg=spacing)
