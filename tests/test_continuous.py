"""Continuous joints: revolute joints of one angle without limits.

Pinocchio models a URDF ``continuous`` joint as an unbounded revolute joint
(``JointModelRUBZ`` and friends: ``nq = 2`` as cos, sin; ``nv = 1``); ftp
rebuilds it as the bounded revolute joint about the same axis with limits
(-inf, +inf) (:mod:`ftp.model.continuous`). Checked here: the Kinova Jaco2's
tip pose and Jacobian, from ftp's compiled kernel and from the rebuilt
Pinocchio model, against Pinocchio's own continuous model at
:math:`(\\cos\\theta, \\sin\\theta)` to 1e-12; its geometry placements; a
URDF with a continuous joint; and the executor's limit check, which does not
fire on a continuous joint turned past 180 degrees (and does on the same
trajectory with a limited joint).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from conftest import ROBOTS, run_captured

import ftp
from ftp.exceptions import RobotError
from ftp.execution.verification import verify_trajectory
from ftp.model.continuous import angles_from_configuration, continuous_joints, revolute_model
from ftp.model.example import load_example
from ftp.model.kinematics import SerialChain
from ftp.model.loaders import example_arm, load_urdf_string

KINOVA_TIP = "j2s6s200_end_effector"
KINOVA_CONTINUOUS = ("j2s6s200_joint_1", "j2s6s200_joint_4", "j2s6s200_joint_6")


def kinova_reference() -> tuple[pin.Model, pin.GeometryModel]:
    """Pinocchio's own Kinova model (continuous joints: nq = 2), reduced to the arm."""
    loaded = load_example("kinova")
    model = loaded.model
    tip = model.frames[model.getFrameId(KINOVA_TIP)]
    chain, joint = set(), int(tip.parentJoint)
    while joint > 0:
        chain.add(joint)
        joint = int(model.parents[joint])
    locked = [j for j in range(1, model.njoints) if j not in chain]
    reduced, geometry = pin.buildReducedModel(
        model, loaded.collision.copy(), locked, loaded.reference
    )
    return reduced, geometry


def circle_configuration(model: pin.Model, angles: np.ndarray) -> np.ndarray:
    """The configuration of ``model`` at one angle per joint (continuous: cos, sin)."""
    q = []
    for j, theta in zip(range(1, model.njoints), angles):
        if model.joints[j].nq == 2:
            q += [np.cos(theta), np.sin(theta)]
        else:
            q.append(theta)
    return np.array(q)


def test_kinova_kinematics_match_pinocchios_continuous_model() -> None:
    reference, geometry_ref = kinova_reference()
    assert reference.nq == 9 and reference.nv == 6  # three joints of two coordinates
    assert continuous_joints(reference) == KINOVA_CONTINUOUS
    arm = example_arm("kinova", KINOVA_TIP)
    assert arm.n == 6 and arm.model.nq == 6
    assert arm.continuous_joints == KINOVA_CONTINUOUS
    frame_ref = reference.getFrameId(KINOVA_TIP)
    data_ref, data = reference.createData(), arm.model.createData()
    geometry = arm.collision_model
    gdata_ref, gdata = geometry_ref.createData(), geometry.createData()
    rng = np.random.default_rng(3)
    angles = rng.uniform(-3 * np.pi, 3 * np.pi, (50, 6))  # past +-180 deg: the angle wraps
    state = arm.chain.evaluate(angles)
    worst = 0.0
    for k, theta in enumerate(angles):
        q_ref = circle_configuration(reference, theta)
        wrapped = theta.copy()
        wrapped[[0, 3, 5]] = (theta[[0, 3, 5]] + np.pi) % (2 * np.pi) - np.pi  # the continuous
        np.testing.assert_allclose(angles_from_configuration(reference, q_ref), wrapped)
        pin.framesForwardKinematics(reference, data_ref, q_ref)
        pin.framesForwardKinematics(arm.model, data, theta)
        jac_ref = pin.computeFrameJacobian(
            reference, data_ref, q_ref, frame_ref, pin.LOCAL_WORLD_ALIGNED
        )
        pose_ref = data_ref.oMf[frame_ref]
        errors = [
            np.abs(data.oMf[arm.tip_frame_id].homogeneous - pose_ref.homogeneous).max(),
            np.abs(state.tip_position_world[k] - pose_ref.translation).max(),
            np.abs(state.tip_rotation_world[k] - pose_ref.rotation).max(),
            np.abs(state.jacobian_world[k] - jac_ref).max(),
        ]
        # the geometry (collision meshes) sits where Pinocchio's own model puts it
        pin.updateGeometryPlacements(reference, data_ref, geometry_ref, gdata_ref)
        pin.updateGeometryPlacements(arm.model, data, geometry, gdata)
        names = {o.name: i for i, o in enumerate(geometry.geometryObjects)}
        for i, obj in enumerate(geometry_ref.geometryObjects):
            placed = gdata.oMg[names[obj.name]].homogeneous
            errors.append(np.abs(placed - gdata_ref.oMg[i].homogeneous).max())
        worst = max(worst, *errors)
    assert worst < 1e-12, worst
    # non-vacuity: the comparison sees a wrong angle (a continuous joint a degree off)
    off = angles[0].copy()
    off[3] += np.radians(1.0)
    pin.framesForwardKinematics(reference, data_ref, circle_configuration(reference, angles[0]))
    moved = arm.chain.evaluate(off[None]).tip_rotation_world[0]
    assert np.abs(moved - data_ref.oMf[frame_ref].rotation).max() > 1e-3


def test_rebuilt_model_keeps_everything_but_the_joint_type() -> None:
    reference, _ = kinova_reference()
    rebuilt = revolute_model(reference)
    model = rebuilt.model
    assert rebuilt.continuous == KINOVA_CONTINUOUS
    assert list(model.names) == list(reference.names)
    assert [f.name for f in model.frames] == [f.name for f in reference.frames]
    assert [int(f.parentJoint) for f in model.frames] == [
        int(f.parentJoint) for f in reference.frames
    ]
    kinds = [model.joints[j].shortname() for j in range(1, model.njoints)]
    assert kinds == ["JointModelRZ"] * 6
    for j in range(1, model.njoints):
        joint = reference.joints[j]
        if model.names[j] in KINOVA_CONTINUOUS:
            assert model.lowerPositionLimit[j - 1] == -np.inf
            assert model.upperPositionLimit[j - 1] == np.inf
        else:
            assert model.lowerPositionLimit[j - 1] == reference.lowerPositionLimit[joint.idx_q]
            assert model.upperPositionLimit[j - 1] == reference.upperPositionLimit[joint.idx_q]
        np.testing.assert_array_equal(model.inertias[j].mass, reference.inertias[j].mass)
    # a model without continuous joints is returned as it is
    assert revolute_model(model).model is model and revolute_model(model).continuous == ()
    # SerialChain itself, given Pinocchio's continuous model, says so without jargon
    with pytest.raises(RobotError, match="is a continuous joint") as caught:
        SerialChain(reference, reference.getFrameId(KINOVA_TIP))
    assert "JointModel" not in str(caught.value)


def planar_text(continuous: bool) -> str:
    """The planar 3R arm, its first joint continuous or revolute with limits +-180 deg."""
    text = (ROBOTS / "planar3r.urdf").read_text()
    first = (
        '<joint name="joint1" type="revolute">\n    <parent link="base"/><child link="link1"/>\n'
        '    <origin xyz="0 0 0"/><axis xyz="0 0 1"/>\n'
        '    <limit lower="-1.7453292519943295" upper="1.7453292519943295" '
        'effort="10" velocity="0"/>'
    )
    assert first in text
    if continuous:
        new = first.replace('type="revolute"', 'type="continuous"').replace(
            'lower="-1.7453292519943295" upper="1.7453292519943295" ', ""
        )
    else:
        new = first.replace("-1.7453292519943295", "-3.141592653589793").replace(
            '"1.7453292519943295"', '"3.141592653589793"'
        )
    return text.replace(first, new)


TASK = """\
name = "planar-{kind}"
[robot]
urdf = "planar3r_{kind}.urdf"
tip = "tip"
[task]
space = "xy"
duration = 4.0
steps = 41
[path]
kind = "circle"
center = [0.0, 0.0]
radius = 2.0
start = [2.0, 0.0]
"""


def write_planar(tmp_path: Path, continuous: bool) -> Path:
    kind = "continuous" if continuous else "limited"
    (tmp_path / f"planar3r_{kind}.urdf").write_text(planar_text(continuous))
    task = tmp_path / f"{kind}.toml"
    task.write_text(TASK.format(kind=kind))
    return task


def test_urdf_continuous_joint_is_a_revolute_joint_without_limits(tmp_path: Path) -> None:
    text = planar_text(continuous=True)
    reference = pin.buildModelFromXML(text)
    assert reference.joints[1].shortname() == "JointModelRUBZ"
    robot = load_urdf_string(text, "tip")
    assert robot.n == 3 and robot.continuous_joints == ["joint1"]
    assert robot.lower[0] == -np.inf and robot.upper[0] == np.inf
    rng = np.random.default_rng(1)
    angles = rng.uniform(-4 * np.pi, 4 * np.pi, (20, 3))
    data = reference.createData()
    tips = robot.chain.evaluate(angles).tip_position_world
    for theta, tip in zip(angles, tips):
        pin.framesForwardKinematics(reference, data, circle_configuration(reference, theta))
        np.testing.assert_allclose(
            tip, data.oMf[reference.getFrameId("tip")].translation, atol=1e-12
        )
    # limits: none for the continuous joint, the others' still hold
    wound = np.array([[10.0, 0.0, 0.0]])
    assert robot.within_limits(wound)[0]
    assert not robot.within_limits(np.array([[0.0, 3.0, 0.0]]))[0]
    code, out, err = run_captured(["info", write_planar(tmp_path, continuous=True)])
    assert code == 0, err
    assert "continuous (no limits, angles wrap): joint1" in out
    assert "JointModel" not in out + err


def test_verify_does_not_fire_a_limit_on_a_wrapped_continuous_joint(tmp_path: Path) -> None:
    """Once round a circle about the base: joint1 turns 360 deg, the arm's shape held.

    At the shape (-60, 60, 60) deg the tip is 2 m from the base on the x axis
    (:math:`|1 + e^{i60} + e^{i120}| = 2`, at 60 deg), so
    :math:`\\theta(t) = (\\alpha(t) - 60^\\circ, 60^\\circ, 60^\\circ)` follows the
    circle of radius 2 at polar angle :math:`\\alpha`. Joint 1 goes past 180
    deg: no limit event on the continuous arm; on the same arm with joint 1
    limited to +-180 deg, the run without failure leaves its limits.
    """
    results = {}
    for continuous in (True, False):
        task = ftp.load_task(write_planar(tmp_path, continuous))
        problem = ftp.PlanningProblem.from_task(task)
        times = problem.times
        alpha = 2 * np.pi * times / task.duration  # the circle starts at (2, 0)
        shape = np.radians([-60.0, 60.0, 60.0])
        trajectory = shape + np.column_stack([alpha, 0 * alpha, 0 * alpha])
        tips = problem.robot.chain.evaluate(trajectory).tip_position_world[:, :2]
        np.testing.assert_allclose(tips, problem.task.path.position(times)[:, :2], atol=1e-9)
        assert np.ptp(trajectory[:, 0]) > np.radians(350)
        results[continuous] = verify_trajectory(problem, times, trajectory, times[:3])
    free = results[True]
    assert free.nominal_event is None or free.nominal_event.kind != "joint_limit"
    assert "joint_limit" not in free.event_kinds
    limited = results[False]
    assert limited.nominal_event is not None and limited.nominal_event.kind == "joint_limit"
