"""The recovery run, the step-by-step controller and the dense reference (issue 26).

``plan.recovery`` against ``ftp verify``'s own batch, bit for bit; a plain loop of
``Controller.step`` against the executor, bit for bit; the dense reference against
Pinocchio's forward kinematics called here, through the planned postures, and its
velocities against finite differences.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import wrap

import ftp
from ftp.exceptions import FtpError
from ftp.execution.control import Executor, Failure, JointReference
from ftp.execution.controller import Controller
from ftp.execution.dense import PathReference, sample_times
from ftp.execution.resolution import DampedLeastSquares
from ftp.execution.verification import verify_trajectory

INSTANTS = np.array([1.0, 2.5])


@pytest.fixture(scope="module")
def rmms_reference(rmms_plan: ftp.Plan) -> PathReference:
    task = rmms_plan.task
    law = DampedLeastSquares.from_settings(task.settings, task.controller)
    assert rmms_plan.trajectory is not None
    reference = JointReference(rmms_plan.times, rmms_plan.trajectory)
    return PathReference(rmms_plan.problem.robot, task.path, reference, law)


def test_recovery_is_verify_run_bit_for_bit(rmms_plan: ftp.Plan) -> None:
    problem = rmms_plan.problem
    result = verify_trajectory(problem, rmms_plan.times, rmms_plan.trajectory, INSTANTS)
    # every joint, and both instants (joint j at the instant j mod 2): each recovery
    # is one executor run of about a second, so not all eight (joint, instant) pairs
    for j, name in enumerate(result.joint_names):
        f = j % len(INSTANTS)
        by_index = rmms_plan.recovery(j, float(INSTANTS[f]))
        assert np.array_equal(by_index.position_error, result.error_curves[j, f])
        assert by_index.completes == bool(result.tolerated[j, f])
        assert by_index.joint == name
    # by URDF name: the same run as by index
    last = len(result.joint_names) - 1
    t = float(INSTANTS[last % len(INSTANTS)])
    by_name = rmms_plan.recovery(result.joint_names[last], t)
    assert np.array_equal(by_name.postures, by_index.postures)
    assert np.array_equal(by_name.position_error, result.error_curves[last, last % len(INSTANTS)])
    # non-vacuity: another instant is another run
    other = rmms_plan.recovery(0, 1.5)
    assert not np.array_equal(other.position_error, result.error_curves[0, 0])


def test_recovery_holds_the_locked_joint_and_velocities_are_held(rmms_plan: ftp.Plan) -> None:
    r = rmms_plan.recovery(1, 2.5)
    after = r.times >= 2.5
    assert np.all(r.locked == after)
    first = int(np.argmax(after))
    assert np.all(r.postures[first:, 1] == r.postures[first, 1])
    assert np.all(r.velocities[first:, 1] == 0.0)
    assert np.any(r.velocities[first:, 0] != 0.0)  # the others still move
    integrated = r.postures[0] + np.cumsum(r.velocities[:-1] * np.diff(r.times)[:, None], axis=0)
    assert np.allclose(integrated, r.postures[1:], atol=1e-12)


def test_recovery_refuses_unknown_joints_and_instants(rmms_plan: ftp.Plan) -> None:
    with pytest.raises(FtpError, match="valid"):
        rmms_plan.recovery("no_such_joint", 1.0)
    with pytest.raises(FtpError, match="out of range"):
        rmms_plan.recovery(7, 1.0)
    with pytest.raises(FtpError, match="outside the path"):
        rmms_plan.recovery(0, rmms_plan.task.duration + 1.0)


def test_controller_in_a_plain_loop_is_the_executor(rmms_plan: ftp.Plan) -> None:
    task = rmms_plan.task
    robot = rmms_plan.problem.robot
    assert rmms_plan.trajectory is not None
    controller = Controller.of(
        robot, task.path, rmms_plan.times, rmms_plan.trajectory, task.settings, task.controller
    )
    run = rmms_plan.recovery(2, 1.0)
    theta = run.postures[0].copy()
    postures = [theta]
    for k, t in enumerate(run.times[:-1]):
        period = float(run.times[k + 1] - t)
        locked = [2] if t >= 1.0 else None
        theta = theta + period * controller.step(theta, float(t), locked=locked, period=period)
        postures.append(theta)
    # bit for bit the executor's numpy loop, to 1e-12 its compiled runs (``run``)
    law = DampedLeastSquares.from_settings(task.settings, task.controller)
    executor = Executor(robot, task.path, law, task.controller.rate_hz, compiled=False)
    reference = JointReference(rmms_plan.times, rmms_plan.trajectory)
    numpy_run = executor.run(reference, [None, Failure(2, 1.0)])
    assert np.array_equal(np.array(postures), numpy_run.postures[1])
    np.testing.assert_allclose(np.array(postures), run.postures, rtol=0.0, atol=1e-12)
    # non-vacuity: without the lock the loop is another run
    free = controller.step(run.postures[-50], float(run.times[-50]))
    assert free[2] != 0.0


def test_dense_reference_on_the_path_by_pinocchio(
    rmms_plan: ftp.Plan, rmms_reference: PathReference
) -> None:
    samples = rmms_reference.sample(100.0)
    robot = rmms_plan.problem.robot
    model = robot.arm.model
    data = model.createData()
    frame = model.getFrameId(robot.arm.tip)
    tips = []
    for q in samples.positions:
        pin.framesForwardKinematics(model, data, q)
        tips.append(data.oMf[frame].translation.copy())
    targets = np.asarray(rmms_plan.task.path.position(samples.times))
    error = np.linalg.norm(np.array(tips)[:, : targets.shape[1]] - targets, axis=1)
    assert error.max() < 1e-8 < rmms_plan.task.controller.position_tolerance
    # non-vacuity: the joint interpolation alone leaves the path between steps
    linear = rmms_reference.reference.at(samples.times)
    assert np.max(np.linalg.norm(robot.tip_positions_world(linear) - targets, axis=1)) > 1e-6


def test_dense_reference_passes_through_the_planned_postures(
    rmms_plan: ftp.Plan, rmms_reference: PathReference
) -> None:
    samples = rmms_reference.sample(100.0)
    at = np.searchsorted(samples.times, rmms_plan.times)
    assert np.allclose(samples.times[at], rmms_plan.times, rtol=0, atol=1e-12)
    assert np.abs(wrap(samples.positions[at] - rmms_plan.trajectory)).max() < 1e-9


def test_dense_velocities_are_finite_differences(rmms_reference: PathReference) -> None:
    samples = rmms_reference.sample(1000.0)
    dt = np.diff(samples.times)[:, None]
    chord = np.diff(samples.positions, axis=0) / dt
    # the trapezoid rule inside each period: exact to O(dt^2) where the velocity is smooth
    trapezoid = 0.5 * (samples.velocities[:-1] + samples.velocities[1:])
    smooth = np.ones(len(chord), dtype=bool)
    steps = np.searchsorted(samples.times, rmms_reference.reference.times)
    smooth[np.clip(np.concatenate([steps - 1, steps]), 0, len(chord) - 1)] = False
    scale = np.abs(chord).max()
    assert np.abs(chord - trapezoid)[smooth].max() < 1e-4 * scale
    # non-vacuity: the velocities shifted by one sample do not match
    assert np.abs(chord[1:] - samples.velocities[:-2])[smooth[1:]].max() > 1e-6 * scale


def test_sample_times_merge_the_steps() -> None:
    times = sample_times(1.0, 4.0, np.array([0.0, 0.3, 0.5, 1.0]))
    assert np.allclose(times, [0.0, 0.25, 0.3, 0.5, 0.75, 1.0])
    with pytest.raises(FtpError, match="rate"):
        sample_times(1.0, 0.0)
