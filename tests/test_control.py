"""The eq. (8) executor: locked joints, temporary failures, tracking, and the shared law.

Most cases run the RMMS arm (paper Section 6) along its planned trajectory.
Position errors are recomputed here with Pinocchio's forward kinematics
(``Robot.tip_positions_world``), not the executor's own batched chain.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from conftest import executor_run, wrap

import ftp
from ftp.execution import verification as verify_module
from ftp.execution.control import Execution, Executor, Failure, JointReference
from ftp.execution.resolution import DampedLeastSquares
from ftp.planner import PlanningProblem
from ftp.settings import ControllerSettings


@pytest.fixture(scope="module")
def rmms_robot(rmms_task: ftp.Task) -> ftp.Robot:
    return rmms_task.build_robot()


@pytest.fixture(scope="module")
def rmms_law(rmms_task: ftp.Task) -> DampedLeastSquares:
    return DampedLeastSquares.from_settings(rmms_task.settings, rmms_task.controller)


@pytest.fixture(scope="module")
def rmms_reference(rmms_plan: ftp.Plan) -> JointReference:
    assert rmms_plan.trajectory is not None
    return JointReference(rmms_plan.times, rmms_plan.trajectory)


@pytest.fixture(scope="module")
def nominal(rmms_task: ftp.Task, rmms_plan: ftp.Plan) -> Execution:
    return executor_run(rmms_plan.problem, rmms_plan.times, rmms_plan.trajectory, None)


def independent_error(task: ftp.Task, robot: ftp.Robot, run: Execution, b: int = 0) -> np.ndarray:
    tips = robot.tip_positions_world(run.postures[b])
    targets = np.asarray(task.path.position(run.times))
    return np.linalg.norm(tips - targets, axis=1)


# --- locked joints --------------------------------------------------------------------------
def test_locked_joint_holds_exactly(
    rmms_task: ftp.Task,
    rmms_robot: ftp.Robot,
    rmms_law: DampedLeastSquares,
    rmms_reference: JointReference,
) -> None:
    t_fail = 2.0
    executor = Executor(rmms_robot, rmms_task.path, rmms_law, 150.0, check_collisions=False)
    failures = [Failure(j, t_fail) for j in range(rmms_robot.n)]
    run = executor.run(rmms_reference, failures)
    after = run.times >= t_fail
    before = ~after
    assert after.any() and before.any()
    for j in range(rmms_robot.n):
        angle = run.postures[j, :, j]
        held = angle[after]
        np.testing.assert_array_equal(held, held[0])  # bit for bit
        assert np.ptp(angle[before]) > 1e-3, f"joint {j + 1} did not move before t*"
        # the other joints keep moving and take over the task
        others = np.delete(run.postures[j][after], j, axis=1)
        assert np.ptp(others, axis=0).max() > 1e-2
        np.testing.assert_array_equal(run.locked[j, :, j], after)
        assert not np.delete(run.locked[j], j, axis=1).any()
        error = independent_error(rmms_task, rmms_robot, run, j)
        np.testing.assert_allclose(error, run.position_error[j], atol=1e-12)
        assert error.max() < 1e-3


def test_locked_column_does_not_matter() -> None:
    rng = np.random.default_rng(10)
    count, m, n = 50, 3, 4
    jac = rng.normal(size=(count, m, n))
    jac[:10] *= 0.01  # some near-singular: damping active
    err = rng.normal(size=(count, m)) * 0.01
    velocity = rng.normal(size=m)
    q = rng.uniform(-np.pi, np.pi, (count, n))
    q_ref = rng.uniform(-np.pi, np.pi, (count, n))
    law = DampedLeastSquares(damping=0.05, threshold=0.1, gain=20.0, nullspace_gain=5.0)
    for j in range(n):
        locked = np.zeros((count, n), dtype=bool)
        locked[:, j] = True
        garbage = jac.copy()
        garbage[:, :, j] = rng.normal(size=(count, m)) * 100.0
        qa = law.velocity(jac, err, velocity, q, q_ref, locked)
        qb = law.velocity(garbage, err, velocity, q, q_ref, locked)
        np.testing.assert_array_equal(qa, qb)
        assert np.all(qa[:, j] == 0.0)
        for got, expected in zip(law.step(garbage, err, locked), law.step(jac, err, locked)):
            np.testing.assert_array_equal(got, expected)
        # and it is the same as the reduced (n - 1)-joint arm
        reduced = np.delete(jac, j, axis=2)
        step_full, _ = law.step(jac, err, locked)
        step_reduced, _ = law.step(reduced, err)
        np.testing.assert_allclose(np.delete(step_full, j, axis=1), step_reduced, atol=1e-12)


class ScrambledMap:
    """A kinematic map whose Jacobian column ``joint`` is noise from call ``start`` on.

    The executor calls the map once per tick, so ``start`` is a tick index.
    """

    def __init__(self, kmap: object, joint: int, start: int, seed: int) -> None:
        self.kmap, self.joint, self.start = kmap, joint, start
        self.calls = 0
        self.rng = np.random.default_rng(seed)

    def error_and_jacobian(
        self, q: np.ndarray, target: np.ndarray, jacobian: bool = True
    ) -> tuple[np.ndarray, np.ndarray]:
        err, jac = self.kmap.error_and_jacobian(q, target, jacobian)  # type: ignore[attr-defined]
        if self.calls >= self.start:
            jac = jac.copy()
            jac[:, :, self.joint] = self.rng.normal(size=jac[:, :, self.joint].shape) * 10.0
        self.calls += 1
        return err, jac


def test_locked_column_does_not_matter_in_the_executor(
    rmms_task: ftp.Task,
    rmms_robot: ftp.Robot,
    rmms_law: DampedLeastSquares,
    rmms_reference: JointReference,
) -> None:
    j, t_fail, duration = 2, 1.0, 2.0
    # (the numpy loop, which reads the map's Jacobians; the kernel reads no locked column)
    executor = Executor(
        rmms_robot, rmms_task.path, rmms_law, 150.0, check_collisions=False, compiled=False
    )
    kmap = executor.kmap
    tick = int(np.searchsorted(executor.ticks(duration), t_fail))
    runs = {}
    for failure in (Failure(j, t_fail), None):
        executor.kmap = kmap
        plain = executor.run(rmms_reference, [failure], duration=duration)
        executor.kmap = ScrambledMap(kmap, j, tick, seed=11)  # type: ignore[assignment]
        scrambled = executor.run(rmms_reference, [failure], duration=duration)
        runs[failure is None] = (plain, scrambled)
    plain, scrambled = runs[False]
    np.testing.assert_array_equal(plain.postures, scrambled.postures)
    np.testing.assert_array_equal(plain.position_error, scrambled.position_error)
    # the scrambling is real: without the failure the column matters
    plain, scrambled = runs[True]
    assert np.abs(plain.postures - scrambled.postures).max() > 1e-3


# --- temporary failure ----------------------------------------------------------------------
@pytest.mark.parametrize("joint", [0, 1, 2, 3])
def test_temporary_failure_returns_smoothly(
    rmms_task: ftp.Task, rmms_plan: ftp.Plan, nominal: Execution, joint: int
) -> None:
    t1, t2 = 1.0, 2.0
    beta = rmms_task.controller.nullspace_gain
    rate = rmms_task.controller.rate_hz
    assert beta == 5.0
    run = executor_run(
        rmms_plan.problem,
        rmms_plan.times,
        rmms_plan.trajectory,
        Failure(joint, t1, recovery_time=t2),
    )
    times = run.times
    q, q_nominal = run.postures[0], nominal.postures[0]
    locked = (times >= t1) & (times < t2)
    np.testing.assert_array_equal(run.locked[0, :, joint], locked)
    held = q[locked, joint]
    np.testing.assert_array_equal(held, held[0])
    assert np.ptp(q[times >= t2, joint]) > 1e-3  # it works again

    gap = np.linalg.norm(wrap(q - q_nominal), axis=1)
    i2 = int(np.searchsorted(times, t2))
    assert gap[i2] > 0.02  # the failure did take the arm off its planned course
    # The null-space term pulls back at rate beta: a discrete first-order decay
    # (1 - beta / f)^k, so after five time constants (1 s) only e^-5 is left.
    for delay in (0.4, 1.0, 1.5):
        i = int(np.searchsorted(times, t2 + delay))
        expected = (1.0 - beta / rate) ** (i - i2)
        assert gap[i] / gap[i2] == pytest.approx(expected, rel=0.15), delay
    after = times >= t2 + 5.0 / beta
    assert gap[after].max() < 0.01 * gap[i2]

    # and the reference itself: as close as in the run without any failure
    reference = JointReference(rmms_plan.times, rmms_plan.trajectory)
    ref = np.array([reference.at(t) for t in times])
    lag = np.linalg.norm(wrap(q_nominal - ref), axis=1)
    distance = np.linalg.norm(wrap(q - ref), axis=1)
    assert distance[after].max() < lag[after].max() + 0.01 * gap[i2]
    assert lag.max() < 0.05  # the nominal run trails the moving reference only slightly

    # no jump: no tick moves more than the pull at t2 plus the nominal motion allows
    steps = np.abs(np.diff(q, axis=0)).max(axis=1)
    nominal_steps = np.abs(np.diff(q_nominal, axis=0)).max(axis=1)
    assert steps.max() < beta / rate * gap[i2] + 2.0 * nominal_steps.max()
    assert steps.max() < 0.1 * gap[i2]
    assert run.max_position_error[0] < 1e-3


def test_failure_locked_interval() -> None:
    permanent = Failure(1, 2.0)
    temporary = Failure(1, 2.0, recovery_time=3.0)
    assert [permanent.locked(t) for t in (1.99, 2.0, 10.0)] == [False, True, True]
    assert [temporary.locked(t) for t in (1.99, 2.0, 2.99, 3.0)] == [False, True, True, False]


# --- tracking -------------------------------------------------------------------------------
def test_executor_tracks_the_path(
    rmms_task: ftp.Task, rmms_plan: ftp.Plan, rmms_robot: ftp.Robot, nominal: Execution
) -> None:
    assert nominal.rate_hz == 150.0
    assert nominal.times[0] == 0.0
    assert nominal.times[-1] == pytest.approx(rmms_task.duration)
    np.testing.assert_allclose(np.diff(nominal.times), 1.0 / 150.0, atol=1e-12)
    error_150 = independent_error(rmms_task, rmms_robot, nominal)
    np.testing.assert_allclose(error_150, nominal.position_error[0], atol=1e-12)
    assert error_150.max() < 1e-4
    assert nominal.within_limits.all() and not nominal.collision.any()

    faster = rmms_task.controller.updated(rate_hz=300.0)
    run_300 = executor_run(rmms_plan.problem, rmms_plan.times, rmms_plan.trajectory, None, faster)
    error_300 = independent_error(rmms_task, rmms_robot, run_300)
    assert error_300.max() < error_150.max()
    # first order in the period: twice the rate, half the error
    assert 1.6 < error_150.max() / error_300.max() < 2.4


def pull_only_run(plan: ftp.Plan, rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (8) as the paper writes it, pull alone in the null space: (times, postures)."""
    problem = plan.problem
    law, kmap, path = problem.resolution, problem.kmap, problem.task.path
    reference = JointReference(plan.times, plan.trajectory)
    times = np.arange(0.0, plan.times[-1] + 0.5 / rate_hz, 1.0 / rate_hz)
    q = plan.trajectory[:1].copy()
    out = [q[0].copy()]
    for t0, t1 in zip(times[:-1], times[1:]):
        err, jac = kmap.error_and_jacobian(q, path.position(t0))
        pdot = (path.position(t1) - path.position(t0)) / (t1 - t0)
        qdot = law.velocity(jac, err, task_velocity=pdot)
        inverse = law.inverse(jac)
        projector = np.eye(q.shape[1]) - inverse[0] @ jac[0]
        qdot = qdot + law.nullspace_gain * (projector @ wrap(reference.at(t0) - q[0]))
        q = q + (t1 - t0) * qdot
        out.append(q[0].copy())
    return times, np.array(out)


def test_executor_follows_the_planned_trajectory(rmms_plan: ftp.Plan, nominal: Execution) -> None:
    """Before a failure the arm is where the planner certified it, not behind.

    With eq. (8)'s pull alone in the null space a first-order system lags a
    moving reference by about :math:`\\dot\\theta_{ft} / \\beta`; the executor
    feeds :math:`\\dot\\theta_{ft}` forward, so a joint locks at the angle the
    planner certified. The pull-only law is re-implemented here (non-vacuity:
    the bound below is one it does not meet).
    """
    reference = JointReference(rmms_plan.times, rmms_plan.trajectory)
    lag = np.abs(wrap(nominal.postures[0] - reference.at(nominal.times))).max()
    times, pulled = pull_only_run(rmms_plan, nominal.rate_hz)
    pull_lag = np.abs(wrap(pulled - reference.at(times))).max()
    assert pull_lag > 5e-3  # [rad] what the paper's law leaves
    assert lag < 0.1 * pull_lag and lag < 1e-3, (lag, pull_lag)


def test_joint_reference_interpolates_the_short_way() -> None:
    reference = JointReference(np.array([0.0, 1.0]), np.array([[np.pi - 0.1], [-np.pi + 0.1]]))
    mid = reference.at(0.5)[0]
    assert abs(wrap(np.array(mid - np.pi))) < 1e-12
    assert reference.at(-1.0)[0] == pytest.approx(np.pi - 0.1)
    assert reference.at(0.25)[0] == pytest.approx(np.pi - 0.05)


# --- one law for the planner and the executor -----------------------------------------------
@pytest.mark.parametrize("which", ["planar", "rmms"])
def test_planner_and_executor_share_one_law(
    request: pytest.FixtureRequest, which: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    task: ftp.Task = request.getfixturevalue(f"{which}_task")
    law = DampedLeastSquares.from_settings(task.settings, task.controller)
    problem = PlanningProblem.from_task(task)
    assert problem.resolution == law
    assert law.threshold == 2.0 * task.settings.sigma_min
    assert law.damping == task.settings.damping
    assert law.gain == task.controller.gain
    assert law.nullspace_gain == task.controller.nullspace_gain

    seen: list[DampedLeastSquares] = []

    class Stop(Exception):
        pass

    class Spy(Executor):
        def __init__(
            self,
            robot: ftp.Robot,
            path: object,
            resolution: DampedLeastSquares,
            *args: object,
            **kwargs: object,
        ) -> None:
            seen.append(resolution)
            raise Stop

    monkeypatch.setattr(verify_module, "Executor", Spy)
    steps = task.times()
    trajectory = np.zeros((len(steps), 3 if which == "planar" else 4))
    with pytest.raises(Stop):
        verify_module.verify_trajectory(problem, steps, trajectory)
    assert seen == [law]
    # an executor setting given to verify reaches the law; the planner's part stays
    other = ControllerSettings(gain=7.0, nullspace_gain=2.0)
    with pytest.raises(Stop):
        verify_module.verify_trajectory(problem, steps, trajectory, controller=other)
    assert seen[1] == replace(law, gain=7.0, nullspace_gain=2.0)


def reference_step(
    jac: np.ndarray, err: np.ndarray, locked: int, damping: float, eps: float
) -> tuple[np.ndarray, float]:
    """J* e for one Jacobian, with the locked column zeroed: written from the formula."""
    j = jac.copy()
    j[:, locked] = 0.0
    sigma = np.linalg.svd(j, compute_uv=False)[-1] if j.shape[0] <= j.shape[1] else 0.0
    lam2 = damping**2 * (1.0 - (sigma / eps) ** 2) if sigma < eps else 0.0
    return j.T @ np.linalg.solve(j @ j.T + lam2 * np.eye(len(j)), err), sigma


@pytest.mark.parametrize("dt", [1.0 / 150.0, 0.05 / 3.0])
def test_executor_velocity_over_one_step_is_the_planner_step(dt: float) -> None:
    rng = np.random.default_rng(12)
    count, m, n = 200, 3, 4
    jac = rng.normal(size=(count, m, n))
    # some close to singular, so that the damping matters
    u, s, vt = np.linalg.svd(jac, full_matrices=False)
    s[:60, -1] = rng.uniform(0.0, 0.02, 60)
    jac = np.einsum("nij,nj,njk->nik", u, s, vt)
    err = rng.normal(size=(count, m)) * 0.01
    law = DampedLeastSquares(damping=0.01, threshold=0.02, gain=50.0, nullspace_gain=5.0)
    one_step = replace(law, gain=1.0 / dt, nullspace_gain=0.0)
    for joint in range(n):
        locked = np.zeros((count, n), dtype=bool)
        locked[:, joint] = True
        planner_step, sigma = law.step(jac, err, locked)
        executor_step = dt * one_step.velocity(jac, err, locked=locked)
        np.testing.assert_allclose(executor_step, planner_step, rtol=1e-10, atol=1e-14)
        # ...even with the null-space inputs present: the gain 0 switches them off
        q = rng.uniform(-np.pi, np.pi, (count, n))
        with_ref = dt * one_step.velocity(jac, err, q=q, q_reference=-q, locked=locked)
        np.testing.assert_allclose(with_ref, planner_step, rtol=1e-10, atol=1e-14)
        # and both are the damped least-squares formula itself
        for k in range(0, count, 7):
            expected, sig = reference_step(jac[k], err[k], joint, law.damping, law.threshold)
            np.testing.assert_allclose(planner_step[k], expected, rtol=1e-8, atol=1e-12)
            assert sigma[k] == pytest.approx(sig, abs=1e-9)
    damped = sigma < law.threshold
    assert damped.any() and (~damped).any()


# --- a null-space drive ---------------------------------------------------------------------
def eq8_step(
    robot: ftp.Robot,
    task: ftp.Task,
    law: DampedLeastSquares,
    q: np.ndarray,
    z: np.ndarray,
    locked: int | None,
    period: float,
) -> np.ndarray:
    """One period of eq. (8) for one posture, written from the formula with Pinocchio.

    theta' = theta + T [J* (p_dot + alpha (p - x)) + beta (I - J* J) z], J* the damped
    inverse of J with the locked column zeroed, and no null-space term while locked.
    """
    jac = robot.task_jacobian(q)
    if locked is not None:
        jac[:, locked] = 0.0
    sigma = np.linalg.svd(jac, compute_uv=False)[-1]
    eps = law.threshold
    lam2 = law.damping**2 * (1.0 - (sigma / eps) ** 2) if sigma < eps else 0.0
    inverse = jac.T @ np.linalg.inv(jac @ jac.T + lam2 * np.eye(len(jac)))
    p0, p1 = task.path.position(0.0), task.path.position(period)
    error = p0 - robot.tip_position_world(q)
    qdot = inverse @ ((p1 - p0) / period + law.gain * error)
    if locked is None:
        qdot = qdot + law.nullspace_gain * (np.eye(robot.n) - inverse @ jac) @ z
    else:
        qdot[locked] = 0.0
    return q + period * qdot


def test_executor_with_a_drive_is_one_step_of_eq8(
    rmms_task: ftp.Task,
    rmms_robot: ftp.Robot,
    rmms_law: DampedLeastSquares,
    rmms_problem: PlanningProblem,
) -> None:
    rng = np.random.default_rng(21)
    near = np.deg2rad([-29.3, 56.8, -8.6, 11.6]) + rng.normal(scale=0.2, size=(5, 4))
    start, _ = ftp.preimage.project(rmms_problem.kmap, near, rmms_problem.targets[0])
    start = start + rng.normal(scale=1e-3, size=start.shape)  # off the path a little

    def drive(q: np.ndarray) -> np.ndarray:
        return np.sin(2.0 * q) + np.array([0.3, -0.2, 0.1, 0.5])

    law = replace(rmms_law, nullspace_gain=3.0)
    executor = Executor(rmms_robot, rmms_task.path, law, 150.0, check_collisions=False)
    failures: list[Failure | None] = [None, None, Failure(1, 0.0), Failure(3, 0.0), None]
    period = executor.period
    run = executor.run(None, failures, duration=period, start=start, drive=drive)
    assert run.postures.shape == (5, 2, 4)
    z = drive(start)
    for b, failure in enumerate(failures):
        joint = None if failure is None else int(failure.joint)
        expected = eq8_step(rmms_robot, rmms_task, law, start[b], z[b], joint, period)
        np.testing.assert_allclose(run.postures[b, 1], expected, rtol=0, atol=1e-12)
    # the drive moved the free runs, in the null space only (to first order)
    still = executor.run(None, failures, duration=period, start=start)
    moved = np.abs(run.postures[:, 1] - still.postures[:, 1]).max(axis=1)
    assert np.all(moved[[0, 1, 4]] > 1e-4) and np.all(moved[[2, 3]] == 0.0)


def test_executor_without_a_reference_needs_a_start(
    rmms_task: ftp.Task, rmms_robot: ftp.Robot, rmms_law: DampedLeastSquares
) -> None:
    executor = Executor(rmms_robot, rmms_task.path, rmms_law, 50.0, check_collisions=False)
    with pytest.raises(ftp.FtpError, match="start posture"):
        executor.run(None, [None], duration=0.1)


def test_drive_of_the_wrong_shape_is_refused(
    rmms_task: ftp.Task, rmms_robot: ftp.Robot, rmms_law: DampedLeastSquares
) -> None:
    executor = Executor(rmms_robot, rmms_task.path, rmms_law, 50.0, check_collisions=False)
    with pytest.raises(ftp.ShapeError, match="drive"):
        executor.run(None, start=np.zeros(4), duration=0.1, drive=lambda q: q[:, :3])


def test_failure_by_name_is_the_failure_by_index(
    rmms_task: ftp.Task,
    rmms_robot: ftp.Robot,
    rmms_law: DampedLeastSquares,
    rmms_reference: JointReference,
    rmms_plan: ftp.Plan,
) -> None:
    assert rmms_robot.joint_names == ["joint1", "joint2", "joint3", "joint4"]
    executor = Executor(rmms_robot, rmms_task.path, rmms_law, 150.0, check_collisions=False)
    by_index = executor.run(rmms_reference, [Failure(2, 1.0), Failure(0, 0.5, 2.0)], duration=3.0)
    by_name = executor.run(
        rmms_reference, [Failure("joint3", 1.0), Failure("joint1", 0.5, 2.0)], duration=3.0
    )
    np.testing.assert_array_equal(by_name.postures, by_index.postures)
    np.testing.assert_array_equal(by_name.locked, by_index.locked)
    assert by_name.locked[0, -1, 2] and by_name.locked[1].any(axis=0)[0]
    assert Failure("joint4", 1.0).resolved(rmms_robot.joint_names) == Failure(3, 1.0)
    one = rmms_plan.recovery("joint2", 2.0)
    two = rmms_plan.recovery(1, 2.0)
    np.testing.assert_array_equal(one.postures, two.postures)
    assert one.joint == two.joint == "joint2" and one.joint_index == 1


# --- bad input ------------------------------------------------------------------------------
@pytest.mark.parametrize("rate", [0.0, -150.0])
def test_executor_rejects_non_positive_rate(
    rmms_task: ftp.Task, rmms_robot: ftp.Robot, rmms_law: DampedLeastSquares, rate: float
) -> None:
    with pytest.raises(ftp.FtpError, match="rate_hz"):
        Executor(rmms_robot, rmms_task.path, rmms_law, rate)


@pytest.mark.parametrize("rate", [float("nan"), float("inf")])
def test_executor_rejects_non_finite_rate(
    rmms_task: ftp.Task, rmms_robot: ftp.Robot, rmms_law: DampedLeastSquares, rate: float
) -> None:
    with pytest.raises(ftp.FtpError, match="rate_hz"):
        Executor(rmms_robot, rmms_task.path, rmms_law, rate)


def test_joint_reference_bad_input() -> None:
    with pytest.raises(ftp.ShapeError):
        JointReference(np.array([0.0, 1.0, 2.0]), np.zeros((2, 4)))
    with pytest.raises(ftp.ShapeError):
        JointReference(np.array([0.0, 1.0]), np.zeros(2))
    for times in ([0.0, 1.0, 1.0], [0.0, 2.0, 1.0]):
        with pytest.raises(ftp.FtpError, match="increasing"):
            JointReference(np.array(times), np.zeros((3, 4)))


def test_failure_joint_out_of_range(
    rmms_task: ftp.Task,
    rmms_robot: ftp.Robot,
    rmms_law: DampedLeastSquares,
    rmms_reference: JointReference,
    rmms_plan: ftp.Plan,
) -> None:
    executor = Executor(rmms_robot, rmms_task.path, rmms_law, 50.0, check_collisions=False)
    valid = r"valid: joint1, joint2, joint3, joint4 or 0\.\.3\)"
    with pytest.raises(ftp.FtpError, match="out of range.*" + valid):
        executor.run(rmms_reference, [None, Failure(4, 1.0)], duration=0.1)
    with pytest.raises(ftp.FtpError, match="unknown failure joint 'elbow'.*" + valid):
        executor.run(rmms_reference, [None, Failure("elbow", 1.0)], duration=0.1)
    with pytest.raises(ftp.ShapeError):
        executor.run(rmms_reference, [None], duration=0.1, start=np.zeros(3))
    # the same rule and the same message in plan.recovery (indices from 0, or names)
    with pytest.raises(ftp.FtpError, match="failure joint 4 out of range.*" + valid):
        rmms_plan.recovery(4, 1.0)
    with pytest.raises(ftp.FtpError, match="failure joint -1 out of range.*" + valid):
        rmms_plan.recovery(-1, 1.0)
    with pytest.raises(ftp.FtpError, match="unknown failure joint 'Joint1'.*" + valid):
        rmms_plan.recovery("Joint1", 1.0)


@pytest.mark.parametrize("joint", [-1, -5])
def test_executor_rejects_negative_failure_joint(
    rmms_task: ftp.Task,
    rmms_robot: ftp.Robot,
    rmms_law: DampedLeastSquares,
    rmms_reference: JointReference,
    joint: int,
) -> None:
    executor = Executor(rmms_robot, rmms_task.path, rmms_law, 50.0, check_collisions=False)
    with pytest.raises(ftp.FtpError, match="out of range"):
        executor.run(rmms_reference, [Failure(joint, 0.0)], duration=0.1)


def test_controller_settings_reach_the_executor(rmms_task: ftp.Task, rmms_plan: ftp.Plan) -> None:
    slow = ControllerSettings(rate_hz=20.0)
    run = executor_run(rmms_plan.problem, rmms_plan.times, rmms_plan.trajectory, None, slow)
    assert run.rate_hz == 20.0
    assert len(run.times) == int(rmms_task.duration * 20.0) + 1
    recovery = rmms_plan.recovery(0, 1.0, slow)
    assert recovery.rate_hz == 20.0
    np.testing.assert_array_equal(recovery.times, run.times)


def test_runs_follow_the_nominal_run_until_they_fail(rmms_plan):
    """Until its joint locks, a run is the nominal run: copying it (what the
    executor does when the runs share a start) gives the arrays simulating
    every run in full gives, exactly; and a run that has failed is simulated."""
    problem = rmms_plan.problem
    law = DampedLeastSquares.from_settings(problem.task.settings, problem.task.controller)
    rate = problem.task.controller.rate_hz
    executor = Executor(problem.robot, problem.task.path, law, rate, compiled=False)
    reference = JointReference(problem.times, rmms_plan.trajectory)
    failures = [None, *(Failure(j, t) for j in range(problem.robot.n) for t in (1.0, 4.0, 7.5))]
    shared = executor.run(reference, failures, duration=9.0)
    starts = np.tile(reference.at(0.0), (len(failures), 1))  # one start per run: all simulated
    full = executor.run(reference, failures, duration=9.0, start=starts)
    for name in ("postures", "position_error", "sigma_min", "within_limits", "collision", "locked"):
        np.testing.assert_array_equal(getattr(shared, name), getattr(full, name), err_msg=name)
    # the compiled runs (shared too) to 1e-12, the booleans exactly
    compiled = Executor(problem.robot, problem.task.path, law, rate)
    kernel_run = compiled.run(reference, failures, duration=9.0)
    for name in ("postures", "position_error", "sigma_min"):
        np.testing.assert_allclose(
            getattr(kernel_run, name), getattr(full, name), rtol=0.0, atol=1e-12, err_msg=name
        )
    for name in ("within_limits", "collision", "locked"):
        np.testing.assert_array_equal(getattr(kernel_run, name), getattr(full, name), err_msg=name)
    # non-vacuity: the failed runs leave the nominal run
    late = shared.times > 8.0
    assert np.abs(shared.postures[1][late] - shared.postures[0][late]).max() > 1e-3
