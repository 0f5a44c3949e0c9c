"""The collision screen: reach bounds that hold, and answers exactly coal's.

``CollisionWorld.reach`` must bound how far any point of a geometry moves
between two postures (checked on the points of the shapes themselves, placed
by Pinocchio); ``pair_reach`` how far a pair's distance changes (coal's
distances); and ``CollisionWorld.screen`` / ``collisions_along`` must return
exactly ``collisions`` on executed runs and on batches made to graze the
obstacles, while sending few rows of free runs to coal. With the bounds
scaled down the screen goes wrong: the checks can fail.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pinocchio as pin
import pytest
from conftest import TASKS, executed_postures, geometry_points, wrap
from hypothesis import given, settings
from hypothesis import strategies as st

import ftp
from ftp.execution.control import Failure
from ftp.model.collision import CollisionWorld
from ftp.model.loaders import load_example_robot


@functools.cache
def shipped_robot(name: str) -> ftp.Robot:
    """A shipped task's robot (planar3r_paredis, panda_pose), or an example-robot-data arm."""
    if name == "ur5":
        return load_example_robot("ur5", "tool0", space="xyz")
    return ftp.load_task(TASKS / f"{name}.toml").build_robot()


def with_clearance(name: str, clearance: float) -> CollisionWorld:
    """The world of shipped task ``name`` with another clearance."""
    task = ftp.load_task(TASKS / f"{name}.toml")
    return dataclasses.replace(task, clearance=clearance).build_robot().world


def random_postures(robot: ftp.Robot, rng: np.random.Generator, count: int) -> np.ndarray:
    """Postures (count, n) uniform within the joint limits (within +-pi where unbounded)."""
    lower = np.maximum(robot.lower, -np.pi)
    upper = np.minimum(robot.upper, np.pi)
    return rng.uniform(lower, upper, (count, robot.n))


def grazing_batch(world: CollisionWorld, robot: ftp.Robot, seed: int) -> np.ndarray:
    """Postures that graze the obstacles: in fine steps into contact and out again.

    Six lines from a free posture to a colliding one (random); on each, the
    first contact is found by bisection, and the batch runs along the line
    from 5 % of its length before that contact to 5 % after, and back (200
    rows each way), then along the whole line in 150 rows.
    """
    rng = np.random.default_rng(seed)
    samples = random_postures(robot, rng, 400)
    hits = world.collisions(samples)
    assert hits.any() and not hits.all()
    free, touching = samples[~hits], samples[hits]
    legs = []
    for i in range(6):
        start, contact = free[i], touching[i]
        low, high = 0.0, 1.0
        for _ in range(30):
            middle = 0.5 * (low + high)
            low, high = (
                (low, middle)
                if world.in_collision(start + middle * (contact - start))
                else (middle, high)
            )
        fine = np.linspace(max(high - 0.05, 0.0), min(high + 0.05, 1.0), 200)[:, None]
        whole = np.linspace(0.0, 1.0, 150)[:, None]
        for steps in (fine, fine[::-1], whole):
            legs.append(start + steps * (contact - start))
    return np.concatenate(legs)


# --- the bounds --------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["planar3r_paredis", "panda_pose", "ur5"])
@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), spread=st.sampled_from([0.01, 0.3, 3.0, 12.0]))
def test_reach_bounds_every_point_of_every_geometry(name: str, seed: int, spread: float) -> None:
    """|p(q') - p(q)| <= sum_k rho_gk |wrap(q'_k - q_k)| for the shapes' points (Pinocchio)."""
    robot = shipped_robot(name)
    world = robot.world
    rho = world.reach
    assert rho is not None
    rng = np.random.default_rng(seed)
    q = random_postures(robot, rng, 1)[0]
    q_next = q + rng.uniform(-spread, spread, robot.n)  # also beyond +-pi: wrapped
    model, data = world.model, world.model.createData()
    placed = []
    for posture in (q, q_next):
        pin.forwardKinematics(model, data, posture)
        placed.append([data.oMi[j].copy() for j in range(model.njoints)])
    bound_of_joint = np.abs(wrap(q_next - q))
    for index, obj in enumerate(world.collision_model.geometryObjects):
        if obj.parentJoint == 0:  # fixed to the world (an obstacle, the base): never moves
            assert not rho[index].any()
            continue
        points = geometry_points(obj.geometry, rng)
        local = points @ obj.placement.rotation.T + obj.placement.translation
        joint = int(obj.parentJoint)
        moved = [local @ m[joint].rotation.T + m[joint].translation for m in placed]
        displacement = np.linalg.norm(moved[1] - moved[0], axis=1).max()
        bound = rho[index] @ bound_of_joint
        assert displacement <= bound * (1 + 1e-12) + 1e-12, (obj.name, displacement, bound)


def test_reach_bounds_are_reached_by_the_stretched_planar_arm() -> None:
    """Stretched out, joint 1 swings link 3's far end by nearly its bound (within 1 %)."""
    world = shipped_robot("planar3r_paredis").world
    rho = world.reach
    assert rho is not None
    objects = world.collision_model.geometryObjects
    index = [g.name for g in objects].index("link3_0")
    obj, turn = objects[index], 1e-4
    model, data = world.model, world.model.createData()
    points = geometry_points(obj.geometry, np.random.default_rng(0), 2000)
    local = points @ obj.placement.rotation.T + obj.placement.translation
    moved = []
    for posture in (np.zeros(3), np.array([turn, 0.0, 0.0])):
        pin.forwardKinematics(model, data, posture)
        placement = data.oMi[int(obj.parentJoint)]
        moved.append(local @ placement.rotation.T + placement.translation)
    displacement = np.linalg.norm(moved[1] - moved[0], axis=1).max()
    assert 0.99 * rho[index, 0] * turn < displacement <= rho[index, 0] * turn


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), spread=st.sampled_from([0.02, 0.5, 4.0]))
def test_pair_reach_bounds_the_change_of_every_pair_distance(seed: int, spread: float) -> None:
    """|d_p(q') - d_p(q)| <= sum_k w_pk |wrap(dq_k)|, coal's distances of the planar arm's pairs."""
    robot = shipped_robot("planar3r_paredis")
    world = robot.world
    weights = world.pair_reach
    assert weights is not None
    rng = np.random.default_rng(seed)
    q = random_postures(robot, rng, 1)[0]
    q_next = q + rng.uniform(-spread, spread, robot.n)
    gmodel = world.collision_model
    distances = []
    for posture in (q, q_next):
        gdata = gmodel.createData()
        pin.updateGeometryPlacements(world.model, world.model.createData(), gmodel, gdata, posture)
        distances.append(
            [pin.computeDistance(gmodel, gdata, i).min_distance for i in range(len(weights))]
        )
    change = np.abs(np.subtract(*distances))
    bound = weights @ np.abs(wrap(q_next - q))
    assert np.all(change <= bound + 1e-6), (change - bound).max()


# --- the screen --------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def planar_runs(planar_problem: ftp.PlanningProblem, planar_plan: ftp.Plan) -> np.ndarray:
    """The planar arm's executed postures: the nominal run and two failures."""
    duration = float(planar_plan.times[-1])
    failures = [None, Failure(0, 0.3 * duration), Failure(2, 0.6 * duration)]
    return executed_postures(planar_problem, planar_plan, failures)


@pytest.fixture(scope="module")
def panda_runs() -> tuple[CollisionWorld, np.ndarray]:
    """The Panda's executed postures (panda_pose at 10 steps): nominal and two failures."""
    task = dataclasses.replace(ftp.load_task(TASKS / "panda_pose.toml"), steps=10)
    problem = ftp.PlanningProblem.from_task(task)
    plan = ftp.solve(problem)
    assert plan.found
    duration = float(plan.times[-1])
    failures = [None, Failure(1, 0.4 * duration), Failure(3, 0.7 * duration)]
    return problem.robot.world, executed_postures(problem, plan, failures)


def test_screen_is_coal_on_executed_planar_runs_and_sends_few_rows(
    planar_robot: ftp.Robot, planar_runs: np.ndarray
) -> None:
    world = planar_robot.world
    expected = world.collisions(planar_runs)
    screened = world.screen(planar_runs)
    np.testing.assert_array_equal(screened.collision, expected)
    np.testing.assert_array_equal(world.collisions_along(planar_runs), expected)
    assert screened.to_coal <= 0.02 * len(planar_runs)  # most rows never reach coal's check
    assert screened.anchors < 0.25 * len(planar_runs)


def test_screen_is_coal_on_executed_panda_runs_and_sends_few_rows(
    panda_runs: tuple[CollisionWorld, np.ndarray],
) -> None:
    world, postures = panda_runs
    expected = world.collisions(postures)
    for stride in (1, 8, 32):
        screened = world.screen(postures, stride=stride)
        np.testing.assert_array_equal(screened.collision, expected)
    assert world.screen(postures).to_coal <= 0.02 * len(postures)


@pytest.mark.parametrize("name", ["planar3r_paredis", "panda_pose"])
def test_screen_is_coal_on_batches_grazing_the_obstacles(name: str) -> None:
    """Into contact and out again (the Panda: a box and the table's half-space)."""
    robot = shipped_robot(name)
    world = robot.world
    batch = grazing_batch(world, robot, seed=1)
    expected = world.collisions(batch)
    assert 0.1 < expected.mean() < 0.9
    for stride in (1, 4, 32, 128):
        screened = world.screen(batch, stride=stride)
        np.testing.assert_array_equal(screened.collision, expected)
    assert world.screen(batch).to_coal < len(batch)  # some rows are cleared, some are not


def test_screen_is_coal_within_the_clearance() -> None:
    """Rows within the clearance but touching nothing collide; the screen agrees at both."""
    robot = shipped_robot("planar3r_paredis")
    batch = grazing_batch(robot.world, robot, seed=2)
    touching = with_clearance("planar3r_paredis", 0.0)
    near = with_clearance("planar3r_paredis", 0.05)
    strict, margin = touching.collisions(batch), near.collisions(batch)
    assert (margin & ~strict).sum() > 10  # rows that only the clearance makes collide
    np.testing.assert_array_equal(touching.collisions_along(batch), strict)
    np.testing.assert_array_equal(near.collisions_along(batch), margin)


def test_a_link_fixed_within_the_clearance_turns_the_screen_off() -> None:
    """The Panda's base is 1 cm above the table: with a 2 cm clearance every posture collides."""
    task = ftp.load_task(TASKS / "panda_pose.toml")
    arm = task.build_arm()  # (a task file with it is refused: no plan could ever be found)
    world = CollisionWorld(arm.model, arm.collision_model, task.obstacles, clearance=0.02)
    assert any(c.link == "panda_link0" for c in world.fixed_contacts())
    batch = random_postures(shipped_robot("panda_pose"), np.random.default_rng(3), 50)
    screened = world.screen(batch)
    assert screened.collision.all() and screened.to_coal == len(batch)


@pytest.mark.parametrize(("name", "scale"), [("planar3r_paredis", 0.1), ("panda_pose", 0.03)])
def test_bounds_scaled_down_make_the_screen_wrong(name: str, scale: float) -> None:
    """Non-vacuity: with rho scaled down the screen clears rows that coal finds colliding.

    The Panda's needs more than rho / 10 (measured: no wrong row at 0.1, some
    at 0.03): its bound adds the joints' offsets along the chain, and the
    anchors' hulls enclose the meshes, both with room to spare.
    """
    robot = shipped_robot(name)
    world = robot.world
    batch = grazing_batch(world, robot, seed=1)
    expected = world.collisions(batch)
    wrong = world.screen(batch, stride=128, reach_scale=scale).collision
    assert (expected & ~wrong).any()


def test_a_flat_mesh_is_screened_as_itself() -> None:
    """A plate's vertices are coplanar: coal's hull would crash the process; the mesh stays."""
    import coal

    model = pin.Model()
    parent = 0
    for index in range(3):
        offset = pin.SE3(np.eye(3), np.array([0.5 if index else 0.0, 0.0, 0.0]))
        parent = model.addJoint(parent, pin.JointModelRZ(), offset, f"j{index + 1}")
    corners = np.array([[0, 0, 0], [0.3, 0, 0], [0, 0.1, 0], [0.3, 0.1, 0]], dtype=float)
    plate = coal.BVHModelOBBRSS()
    plate.beginModel(2, 4)
    plate.addVertices(corners)
    plate.addTriangles(np.array([[0, 1, 2], [1, 3, 2]]))
    plate.endModel()
    geometry = pin.GeometryModel()
    box = coal.Box(0.1, 0.1, 0.1)
    geometry.addGeometryObject(pin.GeometryObject("box", 1, 0, pin.SE3.Identity(), box))
    geometry.addGeometryObject(pin.GeometryObject("plate", 3, 0, pin.SE3.Identity(), plate))
    geometry.addCollisionPair(pin.CollisionPair(0, 1))
    world = CollisionWorld(model, geometry)
    angles = np.linspace(-np.pi, np.pi, 400)
    batch = np.column_stack([np.zeros_like(angles), angles, np.roll(angles, 7)])
    expected = world.collisions(batch)
    assert expected.any() and not expected.all()  # the plate reaches the box in some rows
    np.testing.assert_array_equal(world.collisions_along(batch), expected)


def test_a_row_with_nan_goes_to_coal_alone() -> None:
    """One NaN row among free ones: coal answers it, the screen still clears the others."""
    world = shipped_robot("planar3r_paredis").world
    free = np.tile([1.2, 0.0, 0.0], (200, 1)) + np.linspace(0.0, 0.01, 200)[:, None]
    assert not world.collisions(free).any()
    batch = free.copy()
    batch[100] = np.nan
    screened = world.screen(batch)
    np.testing.assert_array_equal(screened.collision, world.collisions(batch))
    assert screened.to_coal == 1
