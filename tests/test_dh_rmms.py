"""DH tables: the RMMS xacro of Table 2 and ``ftp.model.dh.from_dh``, against plain numpy.

The forward kinematics here are written from the DH definitions alone
(4x4 homogeneous matrices in numpy), independently of Pinocchio, of the
package's ``SerialChain`` and of the URDF writer.

Table 2 of Paredis & Khosla (1996), standard DH rows (d, a, alpha) as printed:
(-0.1373, 0, pi/2), (0.7344, 0, pi/2), (-0.1373, 0.3270, -pi/2),
(-0.1373, 0.4705, 0). The shipped xacro implements these rows with d negated,
because as printed the arm cannot reach the paper's points p1 and p2.
"""

from __future__ import annotations

import io
from collections.abc import Sequence

import numpy as np
import pinocchio as pin
import pytest
from conftest import ROOT
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.optimize import least_squares, minimize

import ftp
from ftp.model.dh import DH_CONVENTIONS, from_dh
from ftp.model.loaders import expand_xacro

XACRO = ROOT / "robots" / "rmms" / "rmms_table2.urdf.xacro"
PI = np.pi
# (d, a, alpha) as printed in Table 2
TABLE2_PRINTED = np.array(
    [
        [-0.1373, 0.0, PI / 2],
        [0.7344, 0.0, PI / 2],
        [-0.1373, 0.3270, -PI / 2],
        [-0.1373, 0.4705, 0.0],
    ]
)
TABLE2_NEGATED = TABLE2_PRINTED * np.array([-1.0, 1.0, 1.0])
LIMIT = np.deg2rad(165.0)
P1 = np.array([0.763, 0.393, 0.783])
P2 = np.array([0.895, 0.331, 0.783])
JOINT1_LOCKED = np.deg2rad(-45.0)


# --- independent DH forward kinematics (plain numpy, batched) --------------------------------
def rot_z(angle: np.ndarray) -> np.ndarray:
    angle = np.asarray(angle, dtype=float)
    out = np.zeros(angle.shape + (4, 4))
    c, s = np.cos(angle), np.sin(angle)
    out[..., 0, 0], out[..., 0, 1], out[..., 1, 0], out[..., 1, 1] = c, -s, s, c
    out[..., 2, 2] = out[..., 3, 3] = 1.0
    return out


def rot_x(angle: np.ndarray) -> np.ndarray:
    angle = np.asarray(angle, dtype=float)
    out = np.zeros(angle.shape + (4, 4))
    c, s = np.cos(angle), np.sin(angle)
    out[..., 1, 1], out[..., 1, 2], out[..., 2, 1], out[..., 2, 2] = c, -s, s, c
    out[..., 0, 0] = out[..., 3, 3] = 1.0
    return out


def trans(x: float = 0.0, z: float = 0.0) -> np.ndarray:
    out = np.eye(4)
    out[0, 3], out[2, 3] = x, z
    return out


def dh_chain(
    rows: np.ndarray, q: np.ndarray, convention: str = "standard"
) -> tuple[np.ndarray, list[np.ndarray]]:
    """Tip transforms (N, 4, 4) and the link polyline points, each (N, 3).

    Rows are (d, a, alpha[, theta]). The polyline runs through every DH frame
    origin and, between two, the corner where the translation turns (after
    Tz(d) in the standard convention, after Tx(a) in the modified one).
    """
    rows = np.atleast_2d(np.asarray(rows, dtype=float))
    q = np.atleast_2d(np.asarray(q, dtype=float))
    theta = rows[:, 3] if rows.shape[1] == 4 else np.zeros(len(rows))
    transform = np.broadcast_to(np.eye(4), (len(q), 4, 4)).copy()
    points = [transform[:, :3, 3].copy()]
    for i, (d, a, alpha) in enumerate(rows[:, :3]):
        joint = rot_z(q[:, i] + theta[i])
        if convention == "standard":
            corner = transform @ joint @ trans(z=d)
            transform = corner @ trans(x=a) @ rot_x(alpha)
        else:
            corner = transform @ rot_x(alpha) @ trans(x=a)
            transform = corner @ joint @ trans(z=d)
        points += [corner[:, :3, 3].copy(), transform[:, :3, 3].copy()]
    return transform, points


def dh_tip(rows: np.ndarray, q: np.ndarray, convention: str = "standard") -> np.ndarray:
    return dh_chain(rows, q, convention)[0]


def robot_tip(robot: ftp.Robot, q_batch: np.ndarray) -> np.ndarray:
    out = np.empty((len(q_batch), 4, 4))
    for k, q in enumerate(q_batch):
        out[k] = robot.tip_pose_world(q).homogeneous
    return out


def assert_same_poses(got: np.ndarray, expected: np.ndarray, tol: float = 1e-9) -> None:
    position = np.abs(got[:, :3, 3] - expected[:, :3, 3]).max()
    rotation = np.abs(got[:, :3, :3] - expected[:, :3, :3]).max()
    assert position < tol, f"tip position differs by {position:.3g} m"
    assert rotation < tol, f"tip rotation differs by {rotation:.3g}"


def distinct(solutions: Sequence[np.ndarray], tol: float = 1e-4) -> list[np.ndarray]:
    unique: list[np.ndarray] = []
    for x in solutions:
        if not any(np.abs(np.angle(np.exp(1j * (x - u)))).max() < tol for u in unique):
            unique.append(x)
    return unique


def ik_joint1_locked(
    rows: np.ndarray, target: np.ndarray, seeds: int, rng: np.random.Generator
) -> list[np.ndarray]:
    """Distinct exact solutions for joints 2..4 within +-165 deg, joint 1 at -45 deg."""

    def residual(x: np.ndarray) -> np.ndarray:
        return dh_tip(rows, np.array([[JOINT1_LOCKED, *x]]))[0, :3, 3] - target

    found = []
    for x0 in rng.uniform(-LIMIT, LIMIT, (seeds, 3)):
        sol = least_squares(residual, x0, bounds=(-LIMIT, LIMIT), xtol=1e-14, ftol=1e-14)
        if np.linalg.norm(residual(sol.x)) < 1e-9:
            found.append(sol.x)
    return distinct(found)


@pytest.fixture(scope="module")
def rmms_robot() -> ftp.Robot:
    return ftp.load_xacro(XACRO, "tip", space="xyz")


@pytest.fixture(scope="module")
def rmms_urdf() -> str:
    return expand_xacro(XACRO)


# --- the RMMS xacro ------------------------------------------------------------------------
def test_helper_is_standard_dh() -> None:
    # One row by hand: Rz(q) Tz(d) Tx(a) Rx(alpha) at q = pi/2 puts a along +y.
    tip = dh_tip(np.array([[0.2, 0.5, PI / 2]]), np.array([[PI / 2]]))[0]
    np.testing.assert_allclose(tip[:3, 3], [0.0, 0.5, 0.2], atol=1e-15)
    np.testing.assert_allclose(tip[:3, :3], [[0, 0, 1], [1, 0, 0], [0, 1, 0]], atol=1e-15)


def test_xacro_tip_is_dh_frame_4_with_negated_d(rmms_robot: ftp.Robot) -> None:
    rng = np.random.default_rng(20)
    q = rng.uniform(-PI, PI, (100, 4))
    assert_same_poses(robot_tip(rmms_robot, q), dh_tip(TABLE2_NEGATED, q))
    # the package's own batched chain agrees too
    np.testing.assert_allclose(
        rmms_robot.task_values(q), dh_tip(TABLE2_NEGATED, q)[:, :3, 3], atol=1e-9
    )
    # and it is not the table as printed
    printed = dh_tip(TABLE2_PRINTED, q)[:, :3, 3]
    assert np.abs(rmms_robot.task_values(q) - printed).max() > 0.5


def test_xacro_jacobian_matches_finite_differences_of_dh(rmms_robot: ftp.Robot) -> None:
    rng = np.random.default_rng(21)
    h = 1e-6
    for q in rng.uniform(-PI, PI, (10, 4)):
        shifted = q + h * np.vstack([np.eye(4), -np.eye(4)])
        tips = dh_tip(TABLE2_NEGATED, shifted)[:, :3, 3]
        numeric = ((tips[:4] - tips[4:]) / (2 * h)).T
        np.testing.assert_allclose(rmms_robot.task_jacobian(q), numeric, atol=1e-8)


def test_expanded_urdf_loads_in_yourdfpy(rmms_urdf: str) -> None:
    yourdfpy = pytest.importorskip("yourdfpy")
    urdf = yourdfpy.URDF.load(io.StringIO(rmms_urdf), load_meshes=False, build_scene_graph=True)
    assert urdf.actuated_joint_names == ["joint1", "joint2", "joint3", "joint4"]
    joints = {j.name: j for j in urdf.robot.joints}
    for name in urdf.actuated_joint_names:
        assert joints[name].type == "revolute"
        assert joints[name].limit.lower == pytest.approx(-LIMIT, abs=1e-12)
        assert joints[name].limit.upper == pytest.approx(LIMIT, abs=1e-12)
    # a third, independent parser of the same file agrees with the DH table
    rng = np.random.default_rng(22)
    q = rng.uniform(-PI, PI, (5, 4))
    expected = dh_tip(TABLE2_NEGATED, q)
    got = []
    for posture in q:
        urdf.update_cfg(posture)
        got.append(urdf.get_transform("tip", "base"))
    assert_same_poses(np.array(got), expected)


def test_xacro_limit_argument(rmms_robot: ftp.Robot) -> None:
    np.testing.assert_allclose(rmms_robot.lower, -np.full(4, LIMIT), atol=1e-12)
    np.testing.assert_allclose(rmms_robot.upper, np.full(4, LIMIT), atol=1e-12)
    narrow = ftp.load_xacro(XACRO, "tip", args={"limit_deg": "90"}, space="xyz")
    np.testing.assert_allclose(narrow.upper, np.full(4, PI / 2), atol=1e-12)
    np.testing.assert_allclose(narrow.lower, -np.full(4, PI / 2), atol=1e-12)


@settings(max_examples=8, deadline=None)
@given(
    st.floats(0.5, 1.0),  # link2_offset [m]
    st.floats(0.2, 0.5),  # link3_length [m]
    st.floats(0.3, 0.6),  # link4_length [m]
)
def test_xacro_module_length_arguments_are_the_dh_rows(
    offset: float, length3: float, length4: float
) -> None:
    """The module-length arguments move the tip exactly as the DH rows with those lengths."""
    lengths = {"link2_offset": offset, "link3_length": length3, "link4_length": length4}
    args = {name: repr(value) for name, value in lengths.items()}
    robot = ftp.load_xacro(XACRO, "tip", args=args, space="xyz")
    rows = TABLE2_NEGATED.copy()
    rows[1, 0], rows[2, 1], rows[3, 1] = -offset, length3, length4
    q = np.random.default_rng(22).uniform(-PI, PI, (20, 4))
    assert_same_poses(robot_tip(robot, q), dh_tip(rows, q))


def test_task_file_robot_args(tmp_path) -> None:
    """``[robot] args`` reaches the xacro file; an undeclared name or a URDF robot is refused."""
    base = (ROOT / "tasks" / "rmms_circle.toml").read_text()
    xacro = (ROOT / "robots" / "rmms" / "rmms_table2.urdf.xacro").as_posix()
    head = base.replace('"../robots/rmms/rmms_table2.urdf.xacro"', f'"{xacro}"')
    task = tmp_path / "args.toml"
    task.write_text(head.replace(f'"{xacro}"', f'"{xacro}"\nargs = {{link3_length = 0.4}}'))
    robot = ftp.load_task(task).build_robot()
    q = np.zeros((1, 4))
    rows = TABLE2_NEGATED.copy()
    rows[2, 1] = 0.4
    assert_same_poses(robot_tip(robot, q), dh_tip(rows, q))
    task.write_text(head.replace(f'"{xacro}"', f'"{xacro}"\nargs = {{link3_lenght = 0.4}}'))
    with pytest.raises(ftp.FtpError, match=r"robot\.args\.link3_lenght.*link3_length"):
        ftp.load_task(task)


def segment_distance(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """Distance (K,) from each point (K, 3) to a polyline (V, 3)."""
    a, b = polyline[:-1], polyline[1:]
    ab = b - a
    length2 = np.maximum(np.sum(ab * ab, axis=1), 1e-300)
    rel = points[:, None] - a[None]
    s = np.clip(np.sum(rel * ab[None], axis=2) / length2, 0.0, 1.0)
    return np.linalg.norm(rel - s[..., None] * ab[None], axis=2).min(axis=1)


def test_rmms_link_tubes_follow_the_dh_links(rmms_robot: ftp.Robot) -> None:
    names = [g.name for g in rmms_robot.world.collision_model.geometryObjects]
    tubes = [n for n in names if "_offset_" in n or "_length_" in n or n.startswith("tool_")]
    assert len(tubes) >= 12
    rng = np.random.default_rng(23)
    for q in rng.uniform(-LIMIT, LIMIT, (5, 4)):
        centres = sphere_centres(rmms_robot, q, prefixes=("link", "tool"))
        _, points = dh_chain(TABLE2_NEGATED, q[None])
        polyline = np.array([p[0] for p in points])
        assert len(centres) >= 8
        assert segment_distance(centres, polyline).max() < 1e-9


# --- reachability: why d is negated ---------------------------------------------------------
def test_table_as_printed_cannot_reach_the_table_height() -> None:
    rng = np.random.default_rng(30)
    q = rng.uniform(-PI, PI, (200_000, 4))
    z = dh_tip(TABLE2_PRINTED, q)[:, 2, 3]
    assert 0.69 < z.max() < 0.71
    # refine the best samples: the true maximum is close to 0.70 m, still short of 0.783 m

    def negative_z(x: np.ndarray) -> float:
        return -float(dh_tip(TABLE2_PRINTED, x[None])[0, 2, 3])

    best = max(-minimize(negative_z, q[i], method="BFGS").fun for i in np.argsort(z)[-5:])
    assert 0.69 < best < 0.71
    assert best < P1[2] - 0.05


def test_p1_unreachable_as_printed() -> None:
    rng = np.random.default_rng(31)

    def residual(x: np.ndarray) -> np.ndarray:
        return dh_tip(TABLE2_PRINTED, x[None])[0, :3, 3] - P1

    closest = min(
        np.linalg.norm(residual(least_squares(residual, x0).x))
        for x0 in rng.uniform(-PI, PI, (20, 4))
    )
    assert closest > 0.05


@pytest.mark.parametrize(
    ("target", "expected_deg"),
    [
        (P1, [(51.7, -18.8, 45.0), (128.7, -36.8, -90.5)]),
        (P2, [(54.1, -20.2, 24.2), (108.0, -30.8, -69.8)]),
    ],
    ids=["p1", "p2"],
)
def test_p1_p2_have_two_postures_with_joint1_at_minus_45(
    target: np.ndarray, expected_deg: list[tuple[float, float, float]]
) -> None:
    rng = np.random.default_rng(32)
    solutions = ik_joint1_locked(TABLE2_NEGATED, target, 60, rng)
    assert len(solutions) == 2
    got = sorted(np.rad2deg(s).tolist() for s in solutions)
    np.testing.assert_allclose(got, expected_deg, atol=0.1)
    for s in solutions:
        assert np.all(np.abs(s) <= LIMIT)


def test_p1_p2_are_reached_by_the_xacro_robot(rmms_robot: ftp.Robot) -> None:
    rng = np.random.default_rng(33)
    for target in (P1, P2):
        for s in ik_joint1_locked(TABLE2_NEGATED, target, 20, rng):
            q = np.array([JOINT1_LOCKED, *s])
            np.testing.assert_allclose(rmms_robot.tip_position_world(q), target, atol=1e-9)
            assert not rmms_robot.world.in_collision(q)


# --- ftp.model.dh.from_dh ---------------------------------------------------------------------
def random_table(rng: np.random.Generator, rows: int) -> np.ndarray:
    d = rng.uniform(-0.5, 0.5, rows)
    a = rng.uniform(-0.5, 0.5, rows)
    alpha = rng.uniform(-PI, PI, rows)
    theta = rng.uniform(-PI, PI, rows)
    table = np.column_stack([d, a, alpha, theta])
    # include the right angles that real tables use (RPY gimbal lock in the origins)
    table[1, 2:] = [PI / 2, PI / 2]
    table[2, 2:] = [-PI / 2, PI]
    return table


@pytest.mark.parametrize("convention", DH_CONVENTIONS)
def test_from_dh_matches_numpy(convention: str) -> None:
    rng = np.random.default_rng(40)
    table = random_table(rng, 5)
    lower = [-1.0, -2.0, -0.5, -3.0, -1.5]
    upper = [1.0, 2.5, 0.5, 3.0, 0.25]
    text = from_dh(table.tolist(), convention, lower=lower, upper=upper)
    robot = ftp.load_urdf_string(text, "tip", space="xyz")
    assert robot.n == 5
    assert robot.joint_names == [f"joint{i}" for i in range(1, 6)]
    np.testing.assert_array_equal(robot.lower, lower)
    np.testing.assert_array_equal(robot.upper, upper)
    q = rng.uniform(-PI, PI, (50, 5))
    assert_same_poses(robot_tip(robot, q), dh_tip(table, q, convention))


def test_conventions_differ() -> None:
    rng = np.random.default_rng(41)
    table = random_table(rng, 5)
    q = rng.uniform(-PI, PI, (10, 5))
    standard = ftp.load_urdf_string(from_dh(table.tolist(), "standard"), "tip")
    modified = ftp.load_urdf_string(from_dh(table.tolist(), "modified"), "tip")
    gap = np.abs(robot_tip(standard, q) - robot_tip(modified, q)).max()
    assert gap > 0.1


def test_from_dh_rows_as_mappings_and_scalar_limits() -> None:
    rng = np.random.default_rng(42)
    table = random_table(rng, 3)
    rows = [dict(zip(("d", "a", "alpha", "theta"), row)) for row in table]
    rows[0].pop("theta")
    table[0, 3] = 0.0
    robot = ftp.load_urdf_string(from_dh(rows, lower=-0.7, upper=1.2), "tip")
    np.testing.assert_array_equal(robot.lower, np.full(3, -0.7))
    np.testing.assert_array_equal(robot.upper, np.full(3, 1.2))
    q = rng.uniform(-PI, PI, (20, 3))
    assert_same_poses(robot_tip(robot, q), dh_tip(table, q))
    default = ftp.load_urdf_string(from_dh(table.tolist()), "tip")
    np.testing.assert_allclose(default.lower, np.full(3, -PI))
    np.testing.assert_allclose(default.upper, np.full(3, PI))


def sphere_centres(
    robot: ftp.Robot, q: np.ndarray, prefixes: tuple[str, ...] = ("",)
) -> np.ndarray:
    """World centres of the collision spheres (capsule ends) named with a prefix."""
    robot.update(q)
    pin.updateGeometryPlacements(
        robot.model, robot.data, robot.world.collision_model, robot.world.collision_data
    )
    return np.array(
        [
            robot.world.collision_data.oMg[i].translation
            for i, g in enumerate(robot.world.collision_model.geometryObjects)
            if type(g.geometry).__name__ == "Sphere" and g.name.startswith(prefixes)
        ]
    )


@pytest.mark.parametrize("convention", DH_CONVENTIONS)
def test_from_dh_collision_geometry_follows_the_links(convention: str) -> None:
    rng = np.random.default_rng(43)
    table = random_table(rng, 5)
    robot = ftp.load_urdf_string(from_dh(table.tolist(), convention, radius=0.02), "tip")
    geometries = robot.world.collision_model.geometryObjects
    assert len(geometries) > 0
    kinds = {type(g.geometry).__name__ for g in geometries}
    assert kinds == {"Cylinder", "Sphere"}
    assert all(g.geometry.radius == pytest.approx(0.02) for g in geometries)
    for q in rng.uniform(-PI, PI, (5, 5)):
        centres = sphere_centres(robot, q)
        _, points = dh_chain(table, q[None], convention)
        polyline = np.array([p[0] for p in points])
        # every capsule end lies on the link polyline, and every DH frame origin is capped
        gaps = np.linalg.norm(centres[:, None] - polyline[None], axis=2)
        assert gaps.min(axis=1).max() < 1e-9
        origins = polyline[2::2]
        assert np.linalg.norm(origins[:, None] - centres[None], axis=2).min(axis=1).max() < 1e-9

    bare = ftp.load_urdf_string(from_dh(table.tolist(), convention, radius=0.0), "tip")
    assert len(bare.world.collision_model.geometryObjects) == 0
    assert "<collision>" not in from_dh(table.tolist(), convention, radius=0.0)


def test_from_dh_unknown_convention() -> None:
    with pytest.raises(ftp.RobotError) as info:
        from_dh([[0.1, 0.2, 0.3]], "craig")
    message = str(info.value)
    assert "craig" in message
    assert "standard" in message and "modified" in message


@pytest.mark.parametrize("row", [[0.1, 0.2], [0.1, 0.2, 0.3, 0.4, 0.5], [[0.1, 0.2, 0.3]]])
def test_from_dh_row_of_wrong_length(row: list[float]) -> None:
    with pytest.raises(ftp.ShapeError) as info:
        from_dh([[0.1, 0.2, 0.3], row])
    assert info.value.name == "rows[1]"


def test_from_dh_mapping_row_with_unknown_key() -> None:
    with pytest.raises(ftp.RobotError) as info:
        from_dh([{"d": 0.1, "a": 0.2, "alpha": 0.0, "offset": 0.3}])
    assert "offset" in str(info.value)
    assert "theta" in str(info.value)
    with pytest.raises(ftp.RobotError, match="missing"):
        from_dh([{"d": 0.1, "a": 0.2}])


def test_from_dh_limit_vector_of_wrong_length() -> None:
    with pytest.raises(ftp.ShapeError):
        from_dh([[0.1, 0.2, 0.3]] * 3, lower=[-1.0, -1.0])


def test_from_dh_empty_table() -> None:
    with pytest.raises(ftp.RobotError):
        from_dh([])


finite = st.floats(min_value=-0.6, max_value=0.6, allow_nan=False)
angle = st.floats(min_value=-PI, max_value=PI, allow_nan=False)
dh_rows = st.lists(st.tuples(finite, finite, angle, angle), min_size=1, max_size=3)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(rows=dh_rows, convention=st.sampled_from(DH_CONVENTIONS), seed=st.integers(0, 2**16))
def test_from_dh_property(
    rows: list[tuple[float, float, float, float]], convention: str, seed: int
) -> None:
    table = np.array(rows)
    robot = ftp.load_urdf_string(from_dh(rows, convention), "tip")
    q = np.random.default_rng(seed).uniform(-PI, PI, (3, len(rows)))
    assert_same_poses(robot_tip(robot, q), dh_tip(table, q, convention))
