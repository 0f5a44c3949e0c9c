"""The vectorised chain against Pinocchio, and Jacobians against finite differences."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import ROBOTS, pin_reference

from ftp import load_urdf_string
from ftp.model.kinematics import SerialChain


def random_chain_urdf(rng: np.random.Generator, n: int) -> str:
    """URDF of an n-joint spatial chain with random placements and axes."""
    links = "".join(f'<link name="l{i}"/>' for i in range(n + 1)) + '<link name="tool"/>'
    joints = []
    for i in range(n):
        xyz = " ".join(f"{v:.6f}" for v in rng.uniform(-0.4, 0.4, 3))
        rpy = " ".join(f"{v:.6f}" for v in rng.uniform(-np.pi, np.pi, 3))
        axis = rng.normal(size=3)
        if i % 3 == 0:
            axis = np.eye(3)[i % 3]  # exercise the aligned joint types too
        axis /= np.linalg.norm(axis)
        ax = " ".join(f"{v:.9f}" for v in axis)
        joints.append(
            f'<joint name="j{i}" type="revolute"><parent link="l{i}"/><child link="l{i + 1}"/>'
            f'<origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{ax}"/>'
            '<limit lower="-3" upper="3" effort="1" velocity="1"/></joint>'
        )
    joints.append(
        f'<joint name="tool_joint" type="fixed"><parent link="l{n}"/><child link="tool"/>'
        '<origin xyz="0.1 0.2 0.3" rpy="0.3 -0.2 0.1"/></joint>'
    )
    return f'<robot name="random">{links}{"".join(joints)}</robot>'


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_chain_matches_pinocchio_on_random_spatial_chains(tmp_path, seed):
    rng = np.random.default_rng(seed)
    urdf = tmp_path / "random.urdf"
    urdf.write_text(random_chain_urdf(rng, 5))
    model = pin.buildModelFromUrdf(str(urdf))
    chain = SerialChain(model, model.getFrameId("tool"))
    q_batch = rng.uniform(-np.pi, np.pi, (50, model.nq))
    state = chain.evaluate(q_batch)
    pos, rot, jac = pin_reference(model, "tool", q_batch)
    np.testing.assert_allclose(state.tip_position_world, pos, atol=1e-12)
    np.testing.assert_allclose(state.tip_rotation_world, rot, atol=1e-12)
    np.testing.assert_allclose(state.jacobian_world, jac, atol=1e-12)


def test_chain_matches_pinocchio_on_planar_arm(planar_robot):
    rng = np.random.default_rng(3)
    q_batch = rng.uniform(-np.pi, np.pi, (100, 3))
    state = planar_robot.chain.evaluate(q_batch)
    pos, _, jac = pin_reference(planar_robot.model, "tip", q_batch)
    np.testing.assert_allclose(state.tip_position_world, pos, atol=1e-12)
    np.testing.assert_allclose(state.jacobian_world, jac, atol=1e-12)


def test_planar_tip_closed_form(planar_robot):
    q = np.deg2rad([45.0, -60.0, -60.0])
    phi = np.cumsum(q)
    expected = np.array([np.cos(phi).sum(), np.sin(phi).sum()])
    np.testing.assert_allclose(planar_robot.tip_position_world(q)[:2], expected, atol=1e-12)


def test_task_jacobian_against_finite_differences(planar_robot):
    rng = np.random.default_rng(4)
    h = 1e-6
    for q in rng.uniform(-np.pi, np.pi, (10, 3)):
        jac = planar_robot.task_jacobian(q)
        numeric = np.column_stack(
            [
                (
                    planar_robot.tip_position_world(q + h * e)[:2]
                    - planar_robot.tip_position_world(q - h * e)[:2]
                )
                / (2 * h)
                for e in np.eye(3)
            ]
        )
        np.testing.assert_allclose(jac, numeric, atol=1e-7)


def test_batched_pinocchio_and_chain_agree(planar_robot):
    rng = np.random.default_rng(5)
    q_batch = rng.uniform(-np.pi, np.pi, (20, 3))
    np.testing.assert_allclose(
        planar_robot.tip_positions_world(q_batch)[:, :2],
        planar_robot.task_values(q_batch),
        atol=1e-12,
    )
    np.testing.assert_allclose(
        planar_robot.task_jacobians(q_batch),
        planar_robot.chain.evaluate(q_batch).jacobian_world[:, :2, :],
        atol=1e-12,
    )


def test_batched_collisions_match_single_calls(planar_task):
    # a robot of its own: at two of these postures link 1 and link 3 (self pair)
    # touch within coal's tolerance, and there the verdict has been seen to
    # depend on what the session's shared robot computed before (noted, open)
    robot = planar_task.build_robot()
    rng = np.random.default_rng(6)
    q_batch = rng.uniform(-np.pi, np.pi, (200, 3))
    batch = robot.world.collisions(q_batch)
    single = np.array([robot.world.in_collision(q) for q in q_batch])
    np.testing.assert_array_equal(batch, single)
    assert batch.any() and not batch.all()


def test_collision_against_analytic_distance(planar_robot):
    # Link 1 along +x passes through the obstacle disc at (0.7, 0), radius 0.2.
    assert planar_robot.world.in_collision(np.zeros(3))
    # theta1 = 20 deg: distance from (0.7, 0) to link 1 is 0.7 sin 20 = 0.239 > 0.21.
    q = np.deg2rad([20.0, 90.0, 90.0])
    assert not planar_robot.world.in_collision(q)
    assert planar_robot.world.obstacle_distance(q) == pytest.approx(
        0.7 * np.sin(np.deg2rad(20)) - 0.21, abs=1e-6
    )
    # theta1 = 15 deg: 0.7 sin 15 = 0.181 < 0.21.
    assert planar_robot.world.in_collision(np.deg2rad([15.0, 90.0, 90.0]))


def test_robot_from_urdf_string_and_limits(planar_task):
    text = (ROBOTS / "planar3r.urdf").read_text()
    robot = load_urdf_string(text, "tip", space="xy")
    np.testing.assert_allclose(np.rad2deg(robot.upper), [100, 150, 150])
    assert (robot.n, robot.m, robot.r) == (3, 2, 1)
    assert robot.within_limits(np.deg2rad([[0, 0, 0], [101, 0, 0]])).tolist() == [True, False]


def pose_error_jacobian_numeric(kmap, q, target, h=1e-6):
    """-d e / d theta of the task error, by central differences (N = 1)."""
    columns = []
    for e in np.eye(len(q)):
        plus, _ = kmap.error_and_jacobian((q + h * e)[None], target, jacobian=False)
        minus, _ = kmap.error_and_jacobian((q - h * e)[None], target, jacobian=False)
        columns.append(-(plus[0] - minus[0]) / (2 * h))
    return np.column_stack(columns)


@pytest.mark.parametrize("seed", [0, 1])
def test_pose_jacobian_against_finite_differences(tmp_path, seed):
    """The pose error's Jacobian: exact where the orientation error vanishes.

    For e = (p_d - p, log(R_d R^T)), -de/dtheta = (J_lin, Jr^{-1}(phi) J_ang)
    with Jr^{-1} the inverse right Jacobian of SO(3) (Pinocchio's Jlog3) and
    phi = log(R_d R^T). The task Jacobian ftp uses is (J_lin, J_ang): equal to
    it at phi = 0, which is where the planner evaluates it (on the preimage).
    """
    from ftp.model.task_space import Pose
    from ftp.preimage import KinematicMap

    rng = np.random.default_rng(10 + seed)
    urdf = tmp_path / "random.urdf"
    urdf.write_text(random_chain_urdf(rng, 7))
    model = pin.buildModelFromUrdf(str(urdf))
    chain = SerialChain(model, model.getFrameId("tool"))
    for q in rng.uniform(-np.pi, np.pi, (5, model.nq)):
        state = chain.evaluate(q[None])
        rotation = state.tip_rotation_world[0]
        target = state.tip_position_world[0] + rng.normal(scale=0.05, size=3)
        # on the preimage's orientation: the Jacobian is exact
        kmap = KinematicMap(chain, Pose(rotation))
        _, jac = kmap.error_and_jacobian(q[None], target)
        np.testing.assert_allclose(jac[0], pose_error_jacobian_numeric(kmap, q, target), atol=1e-7)
        # away from it: the closed form with Jlog3, and not the task Jacobian
        offset = pin.exp3(rng.normal(size=3) * 0.4)
        kmap_off = KinematicMap(chain, Pose(offset @ rotation))
        _, jac_off = kmap_off.error_and_jacobian(q[None], target)
        numeric = pose_error_jacobian_numeric(kmap_off, q, target)
        jr_inv = pin.Jlog3(offset @ rotation @ rotation.T)
        np.testing.assert_allclose(numeric[:3], jac_off[0, :3], atol=1e-7)
        np.testing.assert_allclose(numeric[3:], jr_inv @ jac_off[0, 3:], atol=1e-6)
        assert np.abs(numeric[3:] - jac_off[0, 3:]).max() > 1e-3  # the check can fail
