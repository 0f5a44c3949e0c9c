"""What a failure costs (issue 15, item 3): ``after_failure`` against independent answers.

A hand-made :class:`~ftp.execution.control.Execution` of the planar 3R arm whose
velocity jump and extra path length are known in closed form, its joint-limit
distances by hand and its obstacle clearances from the arm's capsule geometry
by plane geometry (not coal); then real executor runs, recomputed tick by tick
with plain loops, and perturbed so the numbers must move.
"""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest
from conftest import ROOT

import ftp
from ftp.execution.after_failure import AfterFailure, clearance_ticks
from ftp.execution.control import Execution, Executor, Failure, JointReference
from ftp.execution.resolution import DampedLeastSquares
from ftp.execution.verification import verify
from ftp.study.compare import MethodResult, comparison_csv, comparison_markdown

RATE = 10.0  # [Hz]
COUNT = 11  # ticks: t = 0, 0.1, ..., 1.0 s
LOCK = 4  # first locked tick of every failed run (t* in (0.3, 0.4] s)
START = np.array([1.2, 0.9, -0.6])  # [rad], away from the limits and the obstacle
NOMINAL_VELOCITY = np.array([0.3, -0.2, 0.1])  # [rad/s]
#: After the lock: the velocity of each failed run (its locked joint's entry is 0)
AFTER = np.array([[0.0, 0.5, -0.4], [0.6, 0.0, 0.2], [0.1, -0.2, 0.0]])  # [rad/s]

CAPSULE_RADIUS = 0.01  # [m], robots/planar3r.urdf
OBSTACLE_CENTRE = np.array([0.7, 0.0])  # [m], tasks/planar3r_paredis.toml (cylinder about z)
OBSTACLE_RADIUS = 0.2  # [m]


def segment_distance(point: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Distance from a point to the segment ab (plane geometry)."""
    ab = b - a
    s = np.clip(np.dot(point - a, ab) / np.dot(ab, ab), 0.0, 1.0)
    return float(np.linalg.norm(point - (a + s * ab)))


def hand_clearance(q: np.ndarray) -> float:
    """Link-obstacle distance of the planar 3R arm [m]: unit capsules against the cylinder."""
    joints = [np.zeros(2)]
    angle = 0.0
    for qi in q:
        angle += qi
        joints.append(joints[-1] + np.array([np.cos(angle), np.sin(angle)]))
    axis = min(segment_distance(OBSTACLE_CENTRE, a, b) for a, b in zip(joints[:-1], joints[1:]))
    return axis - OBSTACLE_RADIUS - CAPSULE_RADIUS


def hand_execution() -> Execution:
    """Nominal run then one run per joint locked from tick LOCK, velocities constant."""
    times = np.arange(COUNT) / RATE
    nominal = START + NOMINAL_VELOCITY * times[:, None]
    postures = np.repeat(nominal[None], 4, axis=0)
    locked = np.zeros((4, COUNT, 3), dtype=bool)
    for j in range(3):
        after = times[LOCK:] - times[LOCK]
        postures[1 + j, LOCK:] = nominal[LOCK] + AFTER[j] * after[:, None]
        locked[1 + j, LOCK:, j] = True
    sigma = np.tile(np.linspace(1.0, 0.5, COUNT), (4, 1))
    sigma[:, LOCK - 1] = 0.01  # before the lock: must not count
    sigma[1:, LOCK + 2] = [0.2, 0.3, 0.4]
    return Execution(
        times=times,
        postures=postures,
        position_error=np.zeros((4, COUNT)),
        sigma_min=sigma,
        within_limits=np.ones((4, COUNT), dtype=bool),
        collision=np.zeros((4, COUNT), dtype=bool),
        locked=locked,
        rate_hz=RATE,
    )


@pytest.fixture(scope="module")
def hand(planar_robot: ftp.Robot) -> tuple[Execution, AfterFailure]:
    run = hand_execution()
    return run, AfterFailure.of(run, planar_robot, run.times[::2], (3, 1))


# --- closed forms -----------------------------------------------------------------------------
def test_velocity_jump_and_extra_path_in_closed_form(hand: tuple[Execution, AfterFailure]) -> None:
    _, after = hand
    np.testing.assert_array_equal(after.lock_tick[:, 0], LOCK)
    # the failed run moves at AFTER[j] from tick LOCK on, the nominal one at NOMINAL_VELOCITY
    jump = np.linalg.norm(AFTER - NOMINAL_VELOCITY, axis=1)
    np.testing.assert_allclose(after.velocity_jump[:, 0], jump, rtol=1e-12)
    remaining = (COUNT - 1 - LOCK) / RATE  # [s] from the first locked tick to the end
    extra = (np.linalg.norm(AFTER, axis=1) - np.linalg.norm(NOMINAL_VELOCITY)) * remaining
    np.testing.assert_allclose(after.extra_path[:, 0], extra, rtol=1e-12)
    assert (after.extra_path[:, 0] > 0).any() and (after.extra_path[:, 0] < 0).any()


def test_margins_by_hand(planar_robot: ftp.Robot, hand: tuple[Execution, AfterFailure]) -> None:
    run, after = hand
    np.testing.assert_array_equal(after.sigma_min[:, 0], [0.2, 0.3, 0.4])  # not the 0.01 before
    assert after.nominal_sigma_min == 0.01
    lower, upper = np.deg2rad([-100, -150, -150]), np.deg2rad([100, 150, 150])
    for j in range(3):
        q = run.postures[1 + j, LOCK:]
        by_hand = min(min(qi - lo, hi - qi) for row in q for qi, lo, hi in zip(row, lower, upper))
        assert after.limit_distance[j, 0] == pytest.approx(by_hand, abs=1e-12)
    np.testing.assert_array_equal(after.clearance_ticks, [0, 2, 4, 6, 8, 10])
    for j in range(3):
        by_hand = min(hand_clearance(run.postures[1 + j, k]) for k in (4, 6, 8, 10))
        assert after.clearance[j, 0] == pytest.approx(by_hand, abs=5e-6)
    nominal = min(hand_clearance(run.postures[0, k]) for k in (0, 2, 4, 6, 8, 10))
    assert after.nominal_clearance == pytest.approx(nominal, abs=5e-6)


def test_batched_clearance_is_coal_per_pair_and_plane_geometry(planar_robot: ftp.Robot) -> None:
    rng = np.random.default_rng(3)
    postures = rng.uniform(planar_robot.lower, planar_robot.upper, size=(40, 3))
    batched = planar_robot.world.obstacle_distances(postures)
    one_by_one = [planar_robot.world.obstacle_distance(q) for q in postures]
    np.testing.assert_allclose(batched, one_by_one, atol=5e-6)  # GJK on curved shapes: ~1e-6 m
    by_hand = np.array([hand_clearance(q) for q in postures])
    apart = by_hand > 0  # in penetration coal gives a depth, not this signed formula
    np.testing.assert_allclose(batched[apart], by_hand[apart], atol=5e-6)
    assert (batched[~apart] < 0).all()
    assert (~apart).any() and (batched > 0.1).any()  # penetration counts, negative


def test_never_locked_run_costs_nothing(planar_robot: ftp.Robot) -> None:
    run = hand_execution()
    run.locked[1] = False  # joint1 "fails" after the end
    after = AfterFailure.of(run, planar_robot, run.times, (3, 1))
    assert after.lock_tick[0, 0] == COUNT
    assert after.velocity_jump[0, 0] == 0.0 and after.extra_path[0, 0] == 0.0
    assert np.isinf(
        [after.sigma_min[0, 0], after.clearance[0, 0], after.limit_distance[0, 0]]
    ).all()
    # locked at the very last tick: nothing moves after it, one posture is left to measure
    run.locked[2, : COUNT - 1] = False
    run.postures[2, COUNT - 1] = run.postures[0, COUNT - 1]
    last = AfterFailure.of(run, planar_robot, run.times, (3, 1))
    assert last.lock_tick[1, 0] == COUNT - 1
    assert last.velocity_jump[1, 0] == 0.0 and last.extra_path[1, 0] == 0.0
    assert last.sigma_min[1, 0] == run.sigma_min[2, COUNT - 1]
    assert last.clearance[1, 0] == pytest.approx(hand_clearance(run.postures[0, -1]), abs=5e-6)


def test_clearance_ticks_are_bounded_and_keep_both_ends() -> None:
    times = np.arange(901) / 150.0
    steps = np.linspace(0.0, 6.0, 60)
    ticks = clearance_ticks(times, steps, 20)
    assert len(ticks) == 20 and ticks[0] == 0 and ticks[-1] == 900
    assert np.all(times[ticks] >= steps[np.round(np.linspace(0, 59, 20)).astype(int)] - 1e-9)
    assert len(clearance_ticks(times, steps, 100)) == 60


# --- real runs, recomputed by plain loops -----------------------------------------------------
@pytest.fixture(scope="module")
def planar_runs(planar_plan: ftp.Plan) -> tuple[Execution, np.ndarray, list[Failure | None]]:
    problem = planar_plan.problem
    task = problem.task
    law = DampedLeastSquares.from_settings(task.settings, task.controller)
    executor = Executor(problem.robot, task.path, law, task.controller.rate_hz)
    instants = planar_plan.times[[20, 90, 150]]
    failures: list[Failure | None] = [None]
    failures += [Failure(j, float(t)) for j in range(3) for t in instants]
    assert planar_plan.trajectory is not None
    run = executor.run(JointReference(planar_plan.times, planar_plan.trajectory), failures)
    return run, instants, failures


def loop_numbers(run: Execution, b: int, t_fail: float) -> tuple[float, float, float, float]:
    """Velocity jump, extra path, smallest sigma and limit distance of run b, tick by tick."""
    k_star = next(k for k, t in enumerate(run.times) if t >= t_fail)

    def velocity(row: int, k: int) -> np.ndarray:
        if k + 1 == len(run.times):
            return np.zeros(run.postures.shape[2])
        return (run.postures[row, k + 1] - run.postures[row, k]) / (run.times[k + 1] - run.times[k])

    def length(row: int) -> float:
        q = run.postures[row]
        return sum(float(np.linalg.norm(q[k + 1] - q[k])) for k in range(k_star, len(q) - 1))

    jump = float(np.linalg.norm(velocity(b, k_star) - velocity(0, k_star)))
    return jump, length(b) - length(0), float(run.sigma_min[b, k_star:].min()), k_star


def test_real_runs_match_plain_loops(
    planar_plan: ftp.Plan, planar_runs: tuple[Execution, np.ndarray, list[Failure | None]]
) -> None:
    run, instants, failures = planar_runs
    robot = planar_plan.problem.robot
    after = AfterFailure.of(run, robot, planar_plan.times, (3, len(instants)))
    for b, failure in enumerate(failures[1:], start=1):
        assert failure is not None
        j, f = divmod(b - 1, len(instants))
        jump, extra, sigma, k_star = loop_numbers(run, b, failure.time)
        assert after.lock_tick[j, f] == k_star
        assert after.velocity_jump[j, f] == pytest.approx(jump, rel=1e-9)
        assert after.extra_path[j, f] == pytest.approx(extra, rel=1e-9, abs=1e-12)
        assert after.sigma_min[j, f] == sigma
        q = run.postures[b, k_star:]
        limit = np.minimum(q - robot.lower, robot.upper - q).min()
        assert after.limit_distance[j, f] == limit
        measured = [k for k in after.clearance_ticks if k >= k_star]
        clearance = min(robot.world.obstacle_distance(run.postures[b, k]) for k in measured)
        assert after.clearance[j, f] == pytest.approx(clearance, abs=5e-6)
        # the locked joint stops dead: the jump is at least its nominal speed at t*
        nominal_speed = (
            abs(run.postures[0, k_star + 1, j] - run.postures[0, k_star, j]) * run.rate_hz
        )
        assert after.velocity_jump[j, f] >= nominal_speed - 1e-9
    assert after.velocity_jump.min() > 0  # a failure of a moving joint is felt
    # every planner step: a superset of the ticks, so no larger a minimum, the rest unchanged
    every = AfterFailure.of(run, robot, planar_plan.times, (3, len(instants)), len(run.times))
    assert set(after.clearance_ticks) < set(every.clearance_ticks)
    assert np.all(every.clearance <= after.clearance + 5e-6)  # GJK: ~1e-6 m
    assert np.any(every.clearance < after.clearance - 1e-3)  # and it finds lower ones
    np.testing.assert_array_equal(every.velocity_jump, after.velocity_jump)


def test_perturbed_runs_change_the_numbers(
    planar_plan: ftp.Plan, planar_runs: tuple[Execution, np.ndarray, list[Failure | None]]
) -> None:
    run, instants, _ = planar_runs
    robot = planar_plan.problem.robot
    shape = (3, len(instants))
    before = AfterFailure.of(run, robot, planar_plan.times, shape)
    b, j, f = 4, 1, 0  # joint2 failing at the first instant
    k = before.lock_tick[j, f]
    postures = run.postures.copy()
    postures[b, k + 1 :, 0] += 0.05  # a step of 0.05 rad of joint1 right after the lock
    perturbed = Execution(**{**run.__dict__, "postures": postures})
    after = AfterFailure.of(perturbed, robot, planar_plan.times, shape)
    changed = np.zeros(shape, dtype=bool)
    changed[j, f] = True
    assert after.velocity_jump[j, f] != pytest.approx(before.velocity_jump[j, f], abs=0.1)
    assert after.extra_path[j, f] == pytest.approx(before.extra_path[j, f] + 0.05, abs=0.05)
    assert after.extra_path[j, f] != before.extra_path[j, f]
    np.testing.assert_array_equal(after.velocity_jump[~changed], before.velocity_jump[~changed])
    # toward joint1's upper limit: pushed right up to it, the distance is what is left
    postures[b, -1, 0] = robot.upper[0] - 1e-3
    pushed = AfterFailure.of(
        Execution(**{**run.__dict__, "postures": postures}), robot, planar_plan.times, shape
    )
    assert pushed.limit_distance[j, f] == pytest.approx(1e-3, abs=1e-12)
    # and into the obstacle at a measured tick: the clearance goes negative
    postures[b, before.clearance_ticks[-1]] = [0.0, 0.0, 0.0]  # stretched along x, through it
    hit = AfterFailure.of(
        Execution(**{**run.__dict__, "postures": postures}), robot, planar_plan.times, shape
    )
    assert hit.clearance[j, f] == pytest.approx(-OBSTACLE_RADIUS - CAPSULE_RADIUS, abs=1e-6)
    assert before.clearance[j, f] > 0.1


# --- verify.json and the compare table --------------------------------------------------------
@pytest.fixture(scope="module")
def planar_verification(planar_plan: ftp.Plan) -> ftp.Verification:
    return verify(planar_plan, failure_times=planar_plan.times[::10])


def test_summary_reports_the_numbers(
    planar_plan: ftp.Plan, planar_verification: ftp.Verification
) -> None:
    v = planar_verification
    a = v.after_failure
    assert a is not None and a.velocity_jump.shape == v.tolerated.shape
    summary = json.loads(json.dumps(v.summary(), allow_nan=False))["after_failure"]
    assert summary["max_velocity_jump_rad_s"] == pytest.approx(a.velocity_jump.max())
    assert summary["median_extra_path_rad"] == pytest.approx(np.median(a.extra_path))
    assert summary["min_clearance_m"]["all"] == pytest.approx(a.clearance.min())
    assert summary["min_limit_distance_rad"]["tolerated"] == pytest.approx(
        a.limit_distance[v.tolerated].min()
    )
    assert list(summary["per_joint"]) == v.joint_names
    for j, name in enumerate(v.joint_names):
        entry = summary["per_joint"][name]
        assert entry["max_velocity_jump_rad_s"] == pytest.approx(a.velocity_jump[j].max())
        assert entry["min_sigma_min_m_per_rad"]["all"] == pytest.approx(a.sigma_min[j].min())
    j, f = np.unravel_index(np.argmax(a.velocity_jump), a.velocity_jump.shape)
    assert summary["largest_velocity_jump"]["joint"] == v.joint_names[j]
    assert summary["largest_velocity_jump"]["time"] == pytest.approx(v.failure_times[f])
    # a tolerated plan keeps its margins above the planner's floor after every failure
    assert v.all_tolerated
    assert a.sigma_min.min() >= planar_plan.problem.task.settings.sigma_min
    assert a.limit_distance.min() >= 0 and a.clearance.min() > 0


def test_compare_table_has_the_after_failure_columns(
    planar_verification: ftp.Verification,
) -> None:
    v = planar_verification
    a = v.after_failure
    assert a is not None
    results = [
        MethodResult("global planner (ftp)", None, v, 1.0),
        MethodResult("none", None, None, 0),
    ]
    rows = comparison_csv(results, v.joint_names).splitlines()
    header = rows[0].split(",")
    for column in (
        "max velocity jump [rad/s]",
        "median extra path (tolerated) [rad]",
        "min sigma_min after failure (tolerated) [m/rad]",
        "min clearance after failure (tolerated) [m]",
        "min limit distance after failure (tolerated) [deg]",
    ):
        assert column in header
    cells = dict(zip(header, rows[1].split(",")))
    assert float(cells["max velocity jump [rad/s]"]) == pytest.approx(
        a.velocity_jump.max(), rel=1e-2
    )
    assert float(cells["min limit distance after failure (tolerated) [deg]"]) == pytest.approx(
        np.rad2deg(a.limit_distance.min()), rel=1e-2
    )
    assert dict(zip(header, rows[2].split(",")))["median extra path (tolerated) [rad]"] == "-"
    table = comparison_markdown(results, v.joint_names)
    rows_md = [line for line in table.splitlines() if line.startswith("|")]
    assert len(rows_md) == 2 + len(results)  # header, rule, one row a method; a note below
    assert all(line.count("|") == len(header) + 1 for line in rows_md)


def test_clearance_leaves_out_geometry_fixed_to_the_world() -> None:
    """The Panda's base stands 1 cm above the table in every posture: not a clearance."""
    robot = ftp.PlanningProblem.from_task(ftp.load_task(ROOT / "tasks" / "panda_pose.toml")).robot
    world = robot.world
    q = np.array([[0.0, -0.5, 0.0, -2.0, 0.0, 1.8, 0.8]])
    model, gmodel = world.model, world.collision_model
    data, gdata = model.createData(), gmodel.createData()
    pin.updateGeometryPlacements(model, data, gmodel, gdata, q[0])
    objects = gmodel.geometryObjects
    moving, fixed = [], []
    for index, pair in enumerate(gmodel.collisionPairs):
        if index < world._self_pair_count:
            continue
        distance = pin.computeDistance(gmodel, gdata, index).min_distance
        parents = (objects[pair.first].parentJoint, objects[pair.second].parentJoint)
        (moving if any(parents) else fixed).append(distance)
    assert fixed and min(fixed) < min(moving)  # the base would be the closest
    assert world.obstacle_distance(q[0]) == pytest.approx(min(fixed), abs=5e-6)
    assert world.obstacle_distances(q)[0] == pytest.approx(min(moving), abs=5e-6)


def test_clearance_of_meshes_is_their_convex_hulls_lower_bound() -> None:
    """Meshes are measured as their convex hulls: never above coal's mesh distance."""
    problem = ftp.PlanningProblem.from_task(ftp.load_task(ROOT / "tasks" / "ur5_axis.toml"))
    world, robot = problem.robot.world, problem.robot
    q = np.random.default_rng(3).uniform(robot.lower, robot.upper, (30, robot.n))
    hull = world.obstacle_distances(q)
    model, gmodel = world.model, world.collision_model
    data, gdata = model.createData(), gmodel.createData()
    objects = gmodel.geometryObjects
    exact = []
    for posture in q:
        pin.updateGeometryPlacements(model, data, gmodel, gdata, posture)
        exact.append(
            min(
                pin.computeDistance(gmodel, gdata, i).min_distance
                for i, pair in enumerate(gmodel.collisionPairs)
                if i >= world._self_pair_count
                and (objects[pair.first].parentJoint or objects[pair.second].parentJoint)
            )
        )
    exact = np.array(exact)
    assert np.all(hull <= exact + 5e-6)
    assert np.any(hull < exact - 1e-3)  # non-vacuous: some hull is strictly closer
    assert np.all(hull > exact - 0.2)  # and a hull is near its mesh
