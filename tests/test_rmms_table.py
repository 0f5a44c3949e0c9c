"""The RMMS task's table: a coal half-space that the links may not enter."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

import ftp

TASK = Path(__file__).resolve().parent.parent / "tasks" / "rmms_circle.toml"


def test_postures_reaching_into_the_table_collide() -> None:
    robot = ftp.load_task(TASK).build_robot()
    q = np.random.default_rng(3).uniform(-2.8, 2.8, (4000, robot.n))
    tip_z = robot.task_values(q)[:, 2]
    colliding = robot.world.collisions(q)
    beyond = tip_z > 0.80  # the tip itself is 17 mm inside the table: the tool must be in it
    assert beyond.sum() > 20
    assert colliding[beyond].all()
    # far from the table no link touches it (the base drum sits at z < 0); the
    # arm may touch itself there (its computed self pairs)
    _, table_hits = robot.world.collision_causes(q[tip_z < 0.5])
    assert not table_hits.any()


def test_batch_and_single_collision_checks_agree() -> None:
    robot = ftp.load_task(TASK).build_robot()
    q = np.random.default_rng(4).uniform(-2.8, 2.8, (300, robot.n))
    single = np.array([robot.world.in_collision(x) for x in q])
    distance = np.array([robot.world.obstacle_distance(x) for x in q])
    assert np.array_equal(robot.world.collisions(q), single)
    # coal's security margin is the task's clearance (5 mm)
    assert np.all(distance[~single] > robot.world.clearance - 1e-9)
    assert single.any() and not single.all()


def test_collision_causes_equal_every_pair_checked_at_every_posture() -> None:
    """The screened causes (only colliding postures re-checked) equal a check of all pairs."""
    robot = ftp.load_task(TASK).build_robot()
    world = robot.world
    q = np.random.default_rng(5).uniform(-2.8, 2.8, (200, robot.n))
    self_hits, table_hits = world.collision_causes(q)
    # independent: every pair of every posture, straight from Pinocchio
    model, geom = world.model, world.collision_model
    data, gdata = model.createData(), world.collision_data
    pairs = geom.collisionPairs
    obstacle_ids = {geom.getGeometryId(f"obstacle_{i}") for i in range(len(world.obstacles))}
    expected_self = np.zeros(len(q), dtype=bool)
    expected_table = np.zeros(len(q), dtype=bool)
    for row, posture in enumerate(q):
        pin.computeCollisions(model, data, geom, gdata, posture, False)
        for pair, result in zip(pairs, gdata.collisionResults, strict=True):
            if result.isCollision():
                if {pair.first, pair.second} & obstacle_ids:
                    expected_table[row] = True
                else:
                    expected_self[row] = True
    np.testing.assert_array_equal(self_hits, expected_self)
    np.testing.assert_array_equal(table_hits[0], expected_table)
    assert expected_table.any() and not expected_table.all()  # non-vacuity: both occur
