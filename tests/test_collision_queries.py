"""Coal's answers do not hang on the order of a batch, and find links through an obstacle.

Pinocchio's requests warm-start GJK from the pair's previous query and skip
the contact; with them coal called postures of ``tasks/planar3r_paredis.toml``
free whose first link runs through the obstacle (0.21 m deep), even queried
first. :func:`ftp.model.collision.query_each_alone` sets every request of the
collision world; the independent answer here is Pinocchio's distance, pair by
pair, on fresh data.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import TASKS

import ftp

#: Preimage samples of planar3r_paredis that Pinocchio's requests call free
#: (found by comparing every sample's collision answer with its distances).
PENETRATING = np.array(
    [
        [-3.696024091226491e-07, 0.9868389112001292, -2.16722245842905],
        [0.5420557609440255, -2.4076503105223943, 2.1290167139932965],
        [0.5078836916800817, -2.0120520491311824, 1.6342937524220682],
        [0.3042114719297633, -1.8765203958406271, 1.7759873873649088],
    ]
)


@pytest.fixture(scope="module")
def planar_world() -> ftp.Robot:
    """The planar example's robot (a cylinder obstacle in the arm's plane)."""
    return ftp.load_task(TASKS / "planar3r_paredis.toml").build_robot()


def smallest_distance(robot: ftp.Robot, q: np.ndarray) -> float:
    """The smallest distance of any pair of the world at ``q`` [m], fresh data (negative inside)."""
    world = robot.world
    geometry = world.collision_model
    gdata = geometry.createData()
    pin.updateGeometryPlacements(world.model, world.data, geometry, gdata, q)
    pairs = range(len(geometry.collisionPairs))
    return min(pin.computeDistance(geometry, gdata, i).min_distance for i in pairs)


def test_links_through_the_obstacle_collide_in_any_order(planar_world: ftp.Robot) -> None:
    world = planar_world.world
    depths = np.array([smallest_distance(planar_world, q) for q in PENETRATING])
    assert (depths < -1e-5).all()  # the independent answer: every one penetrates
    assert depths.min() < -0.2
    assert world.collisions(PENETRATING).all()
    assert world.collisions(PENETRATING[::-1]).all()
    assert world.collisions_along(PENETRATING).all()
    assert all(world.in_collision(q) for q in PENETRATING)
    # each after a free posture and after a colliding one: the same answer
    free = np.zeros(3) + np.array([1.2, 0.0, 0.0])
    assert not world.in_collision(free)
    for q in PENETRATING:
        assert world.collisions(np.vstack([free, q, PENETRATING[0], q]))[[1, 3]].all()


def test_pinocchios_own_requests_miss_one_of_them(planar_world: ftp.Robot) -> None:
    """Non-vacuity: with the requests Pinocchio makes, coal calls a penetrating posture free.

    (If coal stops doing so, ``query_each_alone``'s reason is gone; its settings
    are coal's own defaults, so they may stay.)
    """
    world = planar_world.world
    geometry = world.collision_model
    answers = []
    for q in PENETRATING:
        gdata = geometry.createData()  # Pinocchio's requests; margins 0 (the world's clearance)
        answers.append(pin.computeCollisions(world.model, world.data, geometry, gdata, q, True))
    assert world.clearance == 0.0
    assert not all(answers)
