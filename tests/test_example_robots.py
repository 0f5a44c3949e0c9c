"""Real arms from example-robot-data, self-collision, and an arm of the user's own.

The Panda and the xArm7 come with mesh collision geometry and an SRDF. Their
limits are checked against the URDF files themselves (read with ElementTree,
not through Pinocchio), their self-collision pairs against the SRDF's
``disable_collisions`` entries; the shipped pose tasks are planned,
certified and verified by the golden-verdict suite (``tests/test_golden.py``).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import example_robot_data as erd
import numpy as np
import pinocchio as pin
import pytest
from conftest import TASKS

import ftp
from ftp.model.dh import from_dh
from ftp.model.loaders import example_robot_names, load_example_robot
from ftp.model.obstacles import Sphere

# model name -> (tip frame, joint names, shipped pose task)
ARMS = {
    "panda": ("panda_hand_tcp", [f"panda_joint{i}" for i in range(1, 8)], "panda_pose.toml"),
    "xarm7": ("link_eef", [f"joint{i}" for i in range(1, 8)], "xarm7_pose.toml"),
}
# elbow fully bent, everything else at zero: within the limits, the hand hits link 1
PANDA_FOLDED = np.array([0.0, 0.0, 0.0, -3.0, 0.0, 0.0, 0.0])


def urdf_limits(path: str | Path, joints: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper limits [rad] of the named joints, read from the URDF XML."""
    root = ET.parse(path).getroot()
    limits = {
        j.get("name"): j.find("limit")
        for j in root.iter("joint")
        if j.get("type") == "revolute" and j.find("limit") is not None
    }
    lower = [float(limits[name].get("lower")) for name in joints]  # type: ignore[union-attr]
    upper = [float(limits[name].get("upper")) for name in joints]  # type: ignore[union-attr]
    return np.array(lower), np.array(upper)


def srdf_disabled(path: str | Path) -> set[frozenset[str]]:
    """The link pairs an SRDF's ``disable_collisions`` entries name."""
    root = ET.parse(path).getroot()
    return {
        frozenset((str(e.get("link1")), str(e.get("link2"))))
        for e in root.iter("disable_collisions")
    }


def pose_ik(
    robot: ftp.Robot, target: np.ndarray, rotation: np.ndarray, q: np.ndarray
) -> np.ndarray:
    """Newton steps on the 6-D pose error from ``q`` (Pinocchio)."""
    for _ in range(100):
        pose = robot.tip_pose_world(q)
        err = np.concatenate([target - pose.translation, pin.log3(rotation @ pose.rotation.T)])
        if np.linalg.norm(err) < 1e-12:
            break
        jac = robot.task_jacobian(q)
        q = q + jac.T @ np.linalg.solve(jac @ jac.T + 1e-9 * np.eye(6), err)
    return np.asarray(q)


@pytest.fixture(scope="module")
def panda() -> ftp.Robot:
    return load_example_robot("panda", "panda_hand_tcp", space="pose")


@pytest.fixture(scope="module")
def panda_task() -> ftp.Task:
    return ftp.load_task(TASKS / "panda_pose.toml")


# --- loading by name -------------------------------------------------------------------------
@pytest.mark.parametrize("name", sorted(ARMS))
def test_model_loads_with_its_urdf_limits(name: str) -> None:
    tip, joints, _ = ARMS[name]
    robot = load_example_robot(name, tip, space="pose")
    assert (robot.n, robot.m, robot.r) == (7, 6, 1)
    assert robot.joint_names == joints
    assert tip in robot.frame_names and robot.tip == tip
    lower, upper = urdf_limits(erd.robots_loader.loader(name).df_path, joints)
    np.testing.assert_array_equal(robot.lower, lower)
    np.testing.assert_array_equal(robot.upper, upper)
    assert robot.reference_posture.shape == (7,)
    assert robot.within_limits(robot.reference_posture).all()


def test_panda_fingers_are_locked_but_keep_their_geometry(panda: ftp.Robot) -> None:
    assert panda.model.nq == 7
    names = [g.name for g in panda.world.collision_model.geometryObjects]
    assert "panda_hand_0" in names and "panda_leftfinger_0" in names
    np.testing.assert_allclose(panda.reference_posture, erd.load("panda").q0[:7])


def test_unknown_model_lists_the_names() -> None:
    with pytest.raises(ftp.RobotError) as info:
        load_example_robot("pandas", "panda_hand")
    message = str(info.value)
    assert "'pandas'" in message
    for name in ("panda", "xarm7", "ur5"):
        assert name in message
    assert example_robot_names() == sorted(erd.robots_loader.ROBOTS)


def test_unknown_model_in_a_task_file(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text((TASKS / "panda_pose.toml").read_text().replace('"panda"', '"no_such_arm"'))
    with pytest.raises(ftp.TaskFileError) as info:
        ftp.load_task(path).build_robot()
    assert info.value.field == "robot.model"
    assert "no_such_arm" in str(info.value) and "panda" in str(info.value)


def test_unknown_frame_lists_the_frames(tmp_path: Path) -> None:
    with pytest.raises(ftp.FrameNotFound) as info:
        load_example_robot("panda", "panda_gripper_tip")
    assert "panda_hand_tcp" in info.value.frames and "panda_link7" in info.value.frames
    assert "panda_hand_tcp" in str(info.value)
    path = tmp_path / "bad_tip.toml"
    path.write_text(
        (TASKS / "panda_pose.toml").read_text().replace('"panda_hand_tcp"', '"panda_gripper_tip"')
    )
    with pytest.raises(ftp.TaskFileError) as file_info:
        ftp.load_task(path).build_robot()
    assert file_info.value.field == "robot.tip"
    assert file_info.value.choices is not None and "panda_hand_tcp" in file_info.value.choices


def test_position_task_on_the_panda_is_refused_by_the_exact_method(tmp_path: Path) -> None:
    text = (TASKS / "panda_pose.toml").read_text()
    text = text.replace('space = "pose"', 'space = "xyz"').replace("rpy_deg = [180, 0, 0]", "")
    text = text.replace("[planner]", '[planner]\nmethod = "exact"  # r = 1 and 2 only')
    path = tmp_path / "panda_xyz.toml"
    path.write_text(text)
    task = ftp.load_task(path)  # a valid task: 7 joints for m = 3
    assert task.build_robot().r == 4
    with pytest.raises(ftp.FtpError) as info:
        ftp.PlanningProblem.from_task(task)
    message = str(info.value)
    assert "the exact method" in message and "handles redundancy r = 1 or 2" in message
    assert "n = 7, m = 3, r = 4" in message


# --- self-collision --------------------------------------------------------------------------
def test_panda_self_pairs_are_the_srdf_filtered_pairs(panda: ftp.Robot) -> None:
    pairs = panda.world.self_collision_pairs
    # what example-robot-data's loader builds (addAllCollisionPairs, then the SRDF)
    wrapper = erd.load("panda")
    objects = wrapper.collision_model.geometryObjects
    expected = {
        (objects[p.first].name, objects[p.second].name)
        for p in wrapper.collision_model.collisionPairs
    }
    assert len(pairs) == 44 and set(pairs) == expected
    disabled = srdf_disabled(erd.robots_loader.loader("panda").srdf_path)
    geometry = {g.name: g for g in panda.world.collision_model.geometryObjects}
    for first, second in pairs:
        a, b = geometry[first], geometry[second]
        assert a.parentJoint != b.parentJoint, (first, second)
        links = frozenset(panda.model.frames[g.parentFrame].name for g in (a, b))
        assert links not in disabled, (first, second)
    # adjacent links and the pairs the SRDF disables are not checked
    assert ("panda_link0_0", "panda_link1_0") not in pairs
    assert ("panda_link7_0", "panda_hand_0") not in pairs


def test_xarm7_self_pairs_follow_its_srdf() -> None:
    robot = load_example_robot("xarm7", "link_eef")
    disabled = srdf_disabled(erd.robots_loader.loader("xarm7").srdf_path)
    geometry = {g.name: g for g in robot.world.collision_model.geometryObjects}
    assert len(robot.world.self_collision_pairs) == 11
    for first, second in robot.world.self_collision_pairs:
        links = frozenset(robot.model.frames[geometry[g].parentFrame].name for g in (first, second))
        assert links not in disabled


def test_reference_posture_is_free_and_folded_posture_hits_itself(panda: ftp.Robot) -> None:
    assert panda.within_limits(PANDA_FOLDED).all()
    assert not panda.world.in_collision(panda.reference_posture)
    assert panda.world.in_collision(PANDA_FOLDED)
    batch = panda.world.collisions(np.stack([panda.reference_posture, PANDA_FOLDED]))
    np.testing.assert_array_equal(batch, [False, True])


def test_clearance_applies_to_obstacle_pairs_only() -> None:
    # at the reference posture the closest self pair is 0.135 m apart
    lonely = load_example_robot("panda", "panda_hand_tcp", clearance=0.2)
    assert not lonely.world.in_collision(lonely.reference_posture)
    assert not lonely.world.collisions(lonely.reference_posture[None])[0]
    assert lonely.world.obstacle_distance(lonely.reference_posture) == float("inf")
    # a sphere beside the tool: no contact, but within the 0.2 m clearance
    tip = lonely.tip_position_world(lonely.reference_posture)
    ball = Sphere(center=(tip + [0.2, 0.0, 0.0]).tolist(), radius=0.05)
    robot = load_example_robot("panda", "panda_hand_tcp", obstacles=[ball], clearance=0.2)
    gap = robot.world.obstacle_distance(robot.reference_posture)
    assert 0.0 < gap < 0.2
    assert robot.world.in_collision(robot.reference_posture)
    assert robot.world.collisions(robot.reference_posture[None])[0]
    far = load_example_robot("panda", "panda_hand_tcp", obstacles=[ball], clearance=gap / 2)
    assert not far.world.in_collision(far.reference_posture)


def test_obstacle_distance_ignores_self_pairs(panda: ftp.Robot) -> None:
    # the folded posture penetrates itself; the only obstacle is far away
    ball = Sphere(center=[3.0, 0.0, 0.5], radius=0.1)
    robot = load_example_robot("panda", "panda_hand_tcp", obstacles=[ball])
    world = robot.world
    assert world.in_collision(PANDA_FOLDED)
    assert world.obstacle_distance(PANDA_FOLDED) > 2.0
    assert len(world.obstacle_collision_pairs) == len(world.collision_model.geometryObjects) - 1
    assert all(second == "obstacle_0" for _, second in world.obstacle_collision_pairs)


def test_batched_collisions_match_single_and_mesh_pairs(panda_task: ftp.Task) -> None:
    """``collisions`` equals ``in_collision``, and the half-space pairs (through the
    meshes' vertex sets) give what the meshes themselves give."""
    robot = panda_task.build_robot()
    world = robot.world
    rng = np.random.default_rng(5)
    q = np.vstack([rng.uniform(robot.lower, robot.upper, (300, 7)), PANDA_FOLDED])
    batch = world.collisions(q)
    assert 0.05 < batch.mean() < 0.95
    np.testing.assert_array_equal(batch, [world.in_collision(x) for x in q])
    # reference: every robot mesh against every obstacle plus the self pairs, directly
    model = world.collision_model
    count = world._robot_geometry_count
    direct = model.copy()
    direct.removeAllCollisionPairs()
    for pair in world.collision_model.collisionPairs[: len(world.self_collision_pairs)]:
        direct.addCollisionPair(pair)
    obstacles = [i for i, g in enumerate(model.geometryObjects) if g.name.startswith("obstacle_")]
    for gid in obstacles:
        for rid in range(count):
            direct.addCollisionPair(pin.CollisionPair(rid, gid))
    data = direct.createData()
    for index, request in enumerate(data.collisionRequests):
        if index >= len(world.self_collision_pairs):
            request.security_margin = world.clearance
    expected = [pin.computeCollisions(robot.model, robot.data, direct, data, x, True) for x in q]
    np.testing.assert_array_equal(batch, expected)


def test_urdf_arms_get_computed_self_pairs(planar_robot: ftp.Robot, rmms_task: ftp.Task) -> None:
    """Without an SRDF a URDF or xacro arm gets computed pairs (tests/test_self_collision.py)."""
    for robot in (planar_robot, rmms_task.build_robot()):
        world = robot.world
        assert world.self_collision_pairs
        assert world.self_pairs_origin.startswith("computed from 3000 random postures")
        total = len(world.collision_model.collisionPairs)
        assert len(world.obstacle_collision_pairs) == total - len(world.self_collision_pairs)
        np.testing.assert_array_equal(robot.reference_posture, np.zeros(robot.n))


# --- the shipped pose tasks ------------------------------------------------------------------
@pytest.mark.parametrize("name", sorted(ARMS))
def test_pose_task_is_reachable_with_its_orientation(name: str) -> None:
    task = ftp.load_task(TASKS / ARMS[name][2])
    robot = task.build_robot()
    assert (robot.space.name, robot.r) == ("pose", 1)
    assert task.rotation_tool_world is not None
    # tool pointing down
    np.testing.assert_allclose(task.rotation_tool_world[:, 2], [0.0, 0.0, -1.0], atol=1e-12)
    q = robot.reference_posture
    for t in np.linspace(0.0, task.duration, 5):
        target = np.asarray(task.path.position(np.array([t])))[0]
        q = pose_ik(robot, target, task.rotation_tool_world, q)
        pose = robot.tip_pose_world(q)
        np.testing.assert_allclose(pose.translation, target, atol=1e-9)
        np.testing.assert_allclose(pose.rotation, task.rotation_tool_world, atol=1e-9)
        assert robot.within_limits(q).all() and not robot.world.in_collision(q), t


# --- an arm of the user's own ----------------------------------------------------------------
ARM_TASK = """
name = "my-arm-circle"
[robot]
urdf = "my_arm.urdf"
tip = "tip"
[task]
space = "xyz"
duration = 5.0
steps = 40
[path]
kind = "circle"
center = [0.8581, 0.4239, 0.783]
radius = 0.1
start = [0.763, 0.393, 0.783]
[[obstacles]]
name = "table"
kind = "halfspace"      # the tip's capsule (radius 0.02) ends 0.02 beyond the tip
point = [0.0, 0.0, 0.81]
normal = [0.0, 0.0, -1.0]
[limits]
lower = [-165, -165, -165, -165]
upper = [165, 165, 165, 165]
[planner]
spacing_deg = 1.0
"""


def test_user_urdf_arm_plans_through_a_task_file(tmp_path: Path) -> None:
    """A 4-joint spatial arm written with ``from_dh`` next to the task file."""
    half_pi = np.pi / 2
    rows = [
        (0.1373, 0.0, half_pi),
        (-0.7344, 0.0, half_pi),
        (0.1373, 0.3270, -half_pi),
        (0.1373, 0.4705, 0.0),
    ]
    (tmp_path / "my_arm.urdf").write_text(from_dh(rows, name="my_arm", radius=0.02))
    (tmp_path / "my_arm.toml").write_text(ARM_TASK)
    task = ftp.load_task(tmp_path / "my_arm.toml")
    robot = task.build_robot()
    assert (robot.n, robot.m, robot.r, robot.name) == (4, 3, 1, "my_arm")
    assert robot.world.self_pairs_origin.startswith("computed from 3000 random postures")
    plan = ftp.plan(task)
    if plan.found:
        assert plan.check() == []
        result = ftp.verify(plan)
        assert result.all_tolerated, result.event_lines(3)
    else:  # a clear report: which steps and which joints
        assert plan.blocking is not None and plan.blocking.empty_steps
        assert any(name in str(plan.blocking) for name in robot.joint_names)


def geometry_differences(ours: pin.GeometryModel, theirs: pin.GeometryModel) -> list[str]:
    """What differs between two geometry models: names, joints, frames, placements, meshes."""
    out = []
    if ours.ngeoms != theirs.ngeoms:
        return [f"{ours.ngeoms} geometries, not {theirs.ngeoms}"]
    for a, b in zip(ours.geometryObjects, theirs.geometryObjects):
        same = (a.name, a.parentJoint, a.parentFrame, a.meshPath) == (
            b.name,
            b.parentJoint,
            b.parentFrame,
            b.meshPath,
        )
        if not same or not a.placement.isApprox(b.placement, 1e-15):
            out.append(a.name)
    return out


def model_differences(ours: pin.Model, theirs: pin.Model) -> list[str]:
    """What differs between two kinematic models: joints, placements, limits, references."""
    out = []
    if list(ours.names) != list(theirs.names) or ours.nq != theirs.nq:
        return ["joints"]
    for j in range(ours.njoints):
        if not ours.jointPlacements[j].isApprox(theirs.jointPlacements[j], 1e-15):
            out.append(f"placement of {ours.names[j]}")
    fields = ("lowerPositionLimit", "upperPositionLimit", "velocityLimit", "effortLimit")
    for field in (*fields, "armature", "rotorInertia", "rotorGearRatio"):
        if not np.array_equal(getattr(ours, field), getattr(theirs, field)):
            out.append(field)
    if [f.name for f in ours.frames] != [f.name for f in theirs.frames]:
        out.append("frames")

    def references(model: pin.Model) -> dict[str, list[float]]:
        return {e.key(): list(e.data()) for e in model.referenceConfigurations}

    if references(ours) != references(theirs):
        out.append("reference configurations")
    return out


@pytest.mark.parametrize("name", ["panda", "ur5", "ur10", "xarm7", "kinova", "solo12"])
def test_collision_only_loading_is_the_loaders_result(name: str) -> None:
    """The loader's recipe without its visual meshes gives the loader's robot; the visuals later.

    ``load_example`` follows ``RobotLoader.__init__`` with the collision
    geometry only (the visual meshes take most of a loader's time) and
    parses the visual geometry on first use; the loader itself is the
    independent answer (ur10: no SRDF; kinova: continuous joints; solo12: a
    free flyer and rotor parameters).
    """
    from example_robot_data import robots_loader

    from ftp.model.example import load_example

    loaded = load_example(name)
    theirs = robots_loader.loader(name)
    robot = theirs.robot
    assert model_differences(loaded.model, robot.model) == []
    assert geometry_differences(loaded.collision, robot.collision_model) == []
    np.testing.assert_array_equal(loaded.reference, robot.q0)
    expected_srdf = theirs.srdf_path if type(theirs).srdf_filename else None
    assert loaded.srdf_path == expected_srdf
    assert geometry_differences(loaded.visual(), robot.visual_model) == []
    # not vacuous: the comparisons see a moved geometry and a changed limit
    moved = robot.visual_model.copy()
    moved.geometryObjects[0].placement.translation += np.array([1e-9, 0.0, 0.0])
    assert geometry_differences(loaded.visual(), moved) == [moved.geometryObjects[0].name]
    changed = robot.model.copy()
    changed.upperPositionLimit = changed.upperPositionLimit + 1e-12
    assert model_differences(loaded.model, changed) == ["upperPositionLimit"]


def test_arm_visual_geometry_is_built_when_first_asked_for() -> None:
    """An example arm's visual model is the loader's, reduced to the chain like its collisions."""
    from example_robot_data import robots_loader

    arm = ftp.load_example_robot("panda", "panda_hand_tcp").arm
    assert callable(arm._visual)  # noqa: SLF001 - not built by loading the arm
    robot = robots_loader.loader("panda").robot
    off_chain = [
        j for j in range(1, robot.model.njoints) if robot.model.names[j] not in arm.joint_names
    ]
    _, (collision, visual) = pin.buildReducedModel(
        robot.model, [robot.collision_model, robot.visual_model], off_chain, robot.q0
    )
    assert geometry_differences(arm.visual_model, visual) == []
    assert [g.name for g in arm.collision_model.geometryObjects] == [
        g.name for g in collision.geometryObjects
    ]
    assert not callable(arm._visual)  # noqa: SLF001 - built once, then kept


def test_a_loader_whose_files_are_missing_is_a_robot_error(monkeypatch: pytest.MonkeyPatch) -> None:
    """The recipe's URDF lookup fails as the loader would: one RobotError naming the model."""
    from example_robot_data import robots_loader
    from example_robot_data.utils import RobotLoader

    from ftp.model.example import load_example

    class Nowhere(RobotLoader):
        path = "nowhere_description"
        urdf_filename = "nowhere.urdf"

    monkeypatch.setitem(robots_loader.ROBOTS, "nowhere_test_arm", Nowhere)
    with pytest.raises(
        ftp.RobotError, match="cannot load example-robot-data model 'nowhere_test_arm'"
    ):
        load_example("nowhere_test_arm")
