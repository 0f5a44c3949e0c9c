"""Task spaces: the tool-axis space's error and Jacobian, its task-file keys, the r refusals."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from conftest import TASKS, run_captured, stderr_lines

import ftp
from ftp.model.loaders import load_example_robot
from ftp.model.task_space import (
    TASK_SPACES,
    Pose,
    Position,
    ToolAxis,
    make_task_space,
    plannable_spaces,
    redundancy_hint,
)
from ftp.preimage import KinematicMap

#: The arms of the finite-difference checks: (model, tip frame, r on "axis").
ARMS = {"ur5": ("tool0", 1), "panda": ("panda_hand_tcp", 2)}


@pytest.fixture(scope="module", params=sorted(ARMS))
def arm(request: pytest.FixtureRequest) -> ftp.Robot:
    tip, _ = ARMS[request.param]
    return load_example_robot(request.param, tip, space="xyz")


def numeric_jacobian(kmap: KinematicMap, q: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Central differences (step 1e-6) of :math:`-e`, the task Jacobian's definition."""
    step = 1e-6
    columns = []
    for j in range(len(q)):
        dq = np.zeros(len(q))
        dq[j] = step
        plus, _ = kmap.error_and_jacobian((q + dq)[None], target, jacobian=False)
        minus, _ = kmap.error_and_jacobian((q - dq)[None], target, jacobian=False)
        columns.append(-(plus[0] - minus[0]) / (2 * step))
    return np.array(columns).T


def pinocchio_axis_error(robot: ftp.Robot, space: ToolAxis, q: np.ndarray) -> np.ndarray:
    """The axis error from Pinocchio's tip pose and the closed form of the log map."""
    placement = robot.tip_pose_world(q)
    a = placement.rotation @ space.tool_axis
    d = space.direction
    angle = np.arctan2(np.linalg.norm(np.cross(a, d)), a @ d)
    phi = angle * np.cross(a, d) / np.linalg.norm(np.cross(a, d))
    return space.basis @ phi


# --- error and Jacobian ----------------------------------------------------------------------
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_axis_jacobian_matches_finite_differences(arm: ftp.Robot, seed: int) -> None:
    """Exact derivative of -e at random postures, and Pinocchio's error and Jacobian agree."""
    rng = np.random.default_rng(seed)
    space = ToolAxis(tool_axis=rng.normal(size=3), direction=rng.normal(size=3))
    robot = load_example_robot(arm.name, arm.tip, space=space)
    assert (robot.m, robot.r) == (5, ARMS[arm.name][1])
    kmap = KinematicMap(robot.chain, robot.space)
    for q in rng.uniform(-np.pi, np.pi, (6, robot.n)):
        target = rng.normal(size=3)
        err, jac = kmap.error_and_jacobian(q[None], target)
        np.testing.assert_allclose(jac[0], numeric_jacobian(kmap, q, target), atol=1e-7)
        # Pinocchio is the reference: its frame Jacobian and tip pose give the same
        np.testing.assert_allclose(robot.task_jacobian(q), jac[0], atol=1e-10)
        np.testing.assert_allclose(err[0, :3], target - robot.tip_position_world(q), atol=1e-12)
        np.testing.assert_allclose(err[0, 3:], pinocchio_axis_error(robot, space, q), atol=1e-12)


def test_axis_jacobian_near_and_on_the_preimage(arm: ftp.Robot) -> None:
    """Where the axis is (nearly) aligned: the series branch; on it J = (J_lin, (u, v)^T J_ang)."""
    rng = np.random.default_rng(5)
    chain = arm.chain
    for q in rng.uniform(-np.pi, np.pi, (4, arm.n)):
        rotation = chain.evaluate(q[None]).tip_rotation_world[0]
        for tilt in (0.0, 1e-6, 1e-3):  # below, near and above the series threshold
            space = ToolAxis(
                tool_axis=[0.0, 0.0, 1.0],
                direction=pin.exp3(tilt * rotation[:, 0]) @ rotation[:, 2],  # tilted about tip x
            )
            kmap = KinematicMap(chain, space)
            target = rng.normal(size=3)
            err, jac = kmap.error_and_jacobian(q[None], target)
            np.testing.assert_allclose(np.linalg.norm(err[0, 3:]), tilt, atol=1e-12)
            np.testing.assert_allclose(jac[0], numeric_jacobian(kmap, q, target), atol=1e-7)
            if tilt == 0.0:
                angular = chain.evaluate(q[None]).jacobian_world[0, 3:]
                np.testing.assert_allclose(jac[0, 3:], space.basis @ angular, atol=1e-12)


def test_axis_error_is_the_angle_and_zero_only_when_aligned() -> None:
    space = ToolAxis(tool_axis=[0.0, 0.0, 2.0], direction=[0.0, 0.0, -3.0])  # normalised
    np.testing.assert_allclose(space.tool_axis, [0, 0, 1])
    np.testing.assert_allclose(space.direction, [0, 0, -1])
    assert np.allclose(np.cross(*space.basis), space.direction)  # (u, v, d) right-handed
    down = np.diag([1.0, -1.0, -1.0])  # tip z pointing down: aligned
    up = np.eye(3)  # the 180-degree flip
    for angle in (0.3, 1.0, 2.5):
        tilted = down @ pin.exp3(np.array([0.0, angle, 0.0]))
        err = space.error(np.array([down, up, tilted]), np.zeros((3, 3)), np.zeros(3))
        assert np.all(err[0] == 0.0)
        np.testing.assert_allclose(np.linalg.norm(err[1, 3:]), np.pi)  # not zero
        np.testing.assert_allclose(np.linalg.norm(err[2, 3:]), angle, atol=1e-12)
    # the rotation about the tool axis is free: it changes nothing
    spun = down @ pin.exp3(np.array([0.0, 0.0, 1.2]))
    assert np.abs(space.error(spun[None], np.zeros((1, 3)), np.zeros(3))).max() < 1e-15


def test_newton_steps_converge_on_an_axis_task(arm: ftp.Robot) -> None:
    """J^+ e drives e to zero: J is the derivative of x = -e, as the planner's steps expect."""
    q = np.array([0.3, -1.2, 1.4, -1.6, -1.4, 0.4, 0.9])[: arm.n]  # away from singularities
    start = arm.tip_pose_world(q)
    tool_axis = np.array([0.0, 0.6, 0.8])
    direction = pin.exp3(np.array([0.15, -0.1, 0.05])) @ start.rotation @ tool_axis
    space = ToolAxis(tool_axis=tool_axis, direction=direction)
    kmap = KinematicMap(arm.chain, space)
    target = start.translation + np.array([0.02, -0.03, 0.01])
    norms = []
    for _ in range(12):
        err, jac = kmap.error_and_jacobian(q[None], target)
        norms.append(float(np.linalg.norm(err)))
        q = q + np.linalg.pinv(jac[0]) @ err[0]
    assert norms[0] > 0.1 and norms[-1] < 1e-12, norms


def test_spaces_by_name() -> None:
    assert TASK_SPACES == ("xy", "xyz", "axis", "pose")
    assert [make_task_space(n).dim for n in TASK_SPACES] == [2, 3, 5, 6]
    assert isinstance(make_task_space("pose", np.diag([1.0, -1.0, -1.0])), Pose)
    assert isinstance(make_task_space("xyz"), Position)
    with pytest.raises(ftp.FtpError, match="valid: xy, xyz, axis, pose"):
        make_task_space("axes")
    with pytest.raises(ftp.FtpError, match="non-zero"):
        ToolAxis(direction=[0.0, 0.0, 0.0])
    with pytest.raises(ftp.FtpError, match="finite"):
        ToolAxis(tool_axis=[0.0, float("nan"), 1.0])
    assert plannable_spaces(6, exact=True) == [("axis", 1)]
    assert plannable_spaces(7, exact=True) == [("axis", 2), ("pose", 1)]
    assert plannable_spaces(3, exact=True) == [("xy", 1)]
    assert redundancy_hint(9, exact=True) == "no task space gives r = 1 or 2 for n = 9"
    # the sampled method plans any r >= 1
    assert plannable_spaces(6) == [("xy", 4), ("xyz", 3), ("axis", 1)]
    assert plannable_spaces(3) == [("xy", 1)]
    assert plannable_spaces(2) == []
    assert redundancy_hint(2) == "no task space gives r >= 1 for n = 2"


# --- task files ------------------------------------------------------------------------------
AXIS_TASK = """\
name = "axis-case"
[robot]
model = "ur5"
tip = "tool0"
[task]
space = "{space}"
duration = 4.0
steps = 10
{extra}
[path]
kind = "polyline"
points = [[0.45, -0.1, 0.2], [0.45, 0.1, 0.2]]
"""


def write_task(tmp_path: Path, space: str = "axis", extra: str = "") -> Path:
    path = tmp_path / f"{space}.toml"
    path.write_text(AXIS_TASK.format(space=space, extra=extra))
    return path


def test_axis_task_file_keys(tmp_path: Path) -> None:
    extra = "tool_axis = [0, -2, 2]\ndirection = [0, 0, -5]"
    task = ftp.load_task(write_task(tmp_path, extra=extra))
    assert task.space == "axis" and isinstance(task.task_space, ToolAxis)
    np.testing.assert_allclose(task.task_space.tool_axis, [0, -(0.5**0.5), 0.5**0.5])
    np.testing.assert_allclose(task.task_space.direction, [0, 0, -1])
    default = ftp.load_task(write_task(tmp_path)).task_space
    assert isinstance(default, ToolAxis)
    np.testing.assert_allclose(default.tool_axis, [0, 0, 1])
    np.testing.assert_allclose(default.direction, [0, 0, -1])


@pytest.mark.parametrize(
    ("space", "extra", "field", "words"),
    [
        ("axis", "direction = [0, 0, 0]", "task.direction", "non-zero"),
        ("axis", "tool_axis = [0.0, 0.0, nan]", "task.tool_axis", "finite"),
        ("axis", "tool_axis = [0, 1]", "task.tool_axis", "shape (3)"),
        ("axis", "rpy_deg = [180, 0, 0]", "task.rpy_deg", 'only applies to space = "pose"'),
        ("pose", "direction = [0, 0, -1]", "task.direction", 'only applies to space = "axis"'),
        ("axes", "", "task.space", "valid: xy, xyz, axis, pose"),
    ],
)
def test_axis_task_file_refusals(
    tmp_path: Path, space: str, extra: str, field: str, words: str
) -> None:
    with pytest.raises(ftp.TaskFileError) as info:
        ftp.load_task(write_task(tmp_path, space, extra))
    assert info.value.field == field
    assert words in str(info.value)


# --- refusing r outside {1, 2} names the spaces that would do ----------------------------------
def exact_method(path: Path) -> Path:
    """The task file with ``[planner] method = "exact"`` (which plans r = 1 and 2 only)."""
    path.write_text(path.read_text() + '\n[planner]\nmethod = "exact"\n')
    return path


def test_info_refuses_a_ur5_position_task_and_points_at_axis(tmp_path: Path) -> None:
    code, out, err = run_captured(["info", str(exact_method(write_task(tmp_path, "xyz")))])
    lines = stderr_lines(err)
    assert code == 2 and len(lines) == 1 and out == "", err
    assert (
        '[task.space] the exact method ([planner] method = "exact") handles redundancy r = 1 or 2'
        in lines[0]
    )
    assert "n = 6, m = 3, r = 3 (space xyz)" in lines[0]
    assert "spaces that give r = 1 or 2 for n = 6: axis (r = 1)" in lines[0]
    # ftp plan refuses it with the same line, before any work
    out_dir = tmp_path / "out"
    xyz = exact_method(write_task(tmp_path, "xyz"))
    code, _, plan_err = run_captured(["plan", str(xyz), "--out", out_dir])
    assert code == 2 and stderr_lines(plan_err) == lines
    # the axis task on the same arm is accepted and says so
    code, out, err = run_captured(["info", str(write_task(tmp_path, "axis"))])
    assert code == 0, err
    assert "axis  (m = 5): tool axis [0, 0, 1] (tip frame) along [0, 0, -1] (world)" in out
    assert "r = 1: plannable" in out


def test_info_and_plan_refuse_r_zero_with_the_hint(tmp_path: Path) -> None:
    task = write_task(tmp_path, "pose")
    for argv in (["info", str(task)], ["plan", str(task), "--out", str(tmp_path / "out")]):
        code, out, err = run_captured(argv)
        lines = stderr_lines(err)
        assert code == 2 and len(lines) == 1 and out == "", err
        assert "[task.space]" in lines[0] and "axis (r = 1)" in lines[0]


def test_shipped_axis_tasks_are_plannable() -> None:
    # a 6-joint arm (r = 1) and a 7-joint arm (r = 2); their verdicts: the golden suite
    for file, r in ((TASKS / "ur5_axis.toml", 1), (TASKS / "panda_axis.toml", 2)):
        task = ftp.load_task(file)
        assert task.space == "axis"
        assert task.build_robot().r == r
