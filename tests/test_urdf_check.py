"""Robot files checked before Pinocchio sees them (issue 23, items 3 and 5).

Every hostile URDF of the issue goes through the public loader
(``ftp.load_urdf_string``) and is refused with one :class:`RobotError` line
naming the element (and, for a count, the limit): the big ones in a
subprocess with a timeout and a 2 GB address-space cap (before the pre-scan
a chain of 5,000 fixed links segfaulted, 1,000 revolute joints took 23 GB,
100k sibling links hung). The NaN collision radius inside an enclosing
obstacle, once certified, is refused at load (exit 2). Non-vacuity: the
shipped robots and an example-robot-data arm pass, with counts checked
against Pinocchio's, and a single mutated number in a shipped robot fails;
the bounds chosen (sizes, axis norms) load and give the same kinematics as
their unit twins. Hypothesis mutates ``robots/planar3r.urdf`` (numbers made
NaN, infinite, huge, tiny, negative or garbage, elements deleted or
duplicated, joint types changed): the loader returns a robot whose geometry
and distances are finite, or raises an FtpError, never anything else (200
examples, 2,000 with ``CI=true`` as in ``test_fuzz_task.py``).
"""

from __future__ import annotations

import copy
import os
import resource
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pinocchio as pin
import pytest
from conftest import ROBOTS, ftp_command, run_captured, stderr_lines, subprocess_env
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

import ftp
from ftp.exceptions import FtpError, RobotError
from ftp.model import urdf_check
from ftp.model.loaders import expand_xacro
from ftp.model.obstacles import Sphere
from ftp.model.urdf_check import check_urdf_text

PLANAR = (ROBOTS / "planar3r.urdf").read_text()
MEMORY_CAP = 2 << 30  # [bytes] address space of a probe subprocess
PROBE_SECONDS = 60.0  # a probe's timeout (a refusal takes well under a second)
LIMIT = '<limit lower="-3" upper="3" effort="1" velocity="1"/>'
CI = os.environ.get("CI") == "true"
OUTCOMES: Counter[str] = Counter()


# -- hostile URDF text ----------------------------------------------------------


def chain(count: int, kind: str = "fixed") -> str:
    """A chain of ``count`` joints of one kind, each link written before its joint."""
    parts = ['<robot name="chain"><link name="l0"/>']
    for i in range(1, count + 1):
        extra = f'<axis xyz="0 0 1"/>{LIMIT}' if kind == "revolute" else ""
        parts.append(
            f'<link name="l{i}"/><joint name="j{i}" type="{kind}"><parent link="l{i - 1}"/>'
            f'<child link="l{i}"/><origin xyz="0.01 0 0"/>{extra}</joint>'
        )
    parts.append("</robot>")
    return "".join(parts)


def siblings(count: int) -> str:
    """``count`` links fixed to one root link."""
    links = "".join(f'<link name="s{i}"/>' for i in range(count))
    joints = "".join(
        f'<joint name="f{i}" type="fixed"><parent link="root"/><child link="s{i}"/></joint>'
        for i in range(count)
    )
    return f'<robot name="siblings"><link name="root"/>{links}{joints}</robot>'


def planar(old: str, new: str, count: int = 1) -> str:
    """The planar 3R arm with the first ``count`` occurrences of ``old`` replaced (-1: all)."""
    assert old in PLANAR
    return PLANAR.replace(old, new, count)


def refused(text: str, trusted: bool = False) -> str:
    """The one-line RobotError message of loading ``text`` (in-process).

    ``trusted`` skips the loader's own mesh and size checks, which run first
    (the pre-scan alone then decides).
    """
    with pytest.raises(RobotError) as info:
        ftp.load_urdf_string(text, "tip", trusted=trusted)
    message = str(info.value)
    assert "\n" not in message
    return message


PROBE = f"""
import resource, sys
resource.setrlimit(resource.RLIMIT_AS, ({MEMORY_CAP}, {MEMORY_CAP}))
import ftp
from ftp.exceptions import RobotError
text = open(sys.argv[1]).read()
try:
    ftp.load_urdf_string(text, "tip")
except RobotError as exc:
    print(exc)
    sys.exit(0)
sys.exit(5)
"""


def refused_in_subprocess(text: str, tmp_path: Path) -> str:
    """The RobotError of loading ``text`` in a capped subprocess (2 GB, 60 s)."""
    path = tmp_path / "robot.urdf"
    path.write_text(text)
    proc = subprocess.run(
        [sys.executable, "-c", PROBE, str(path)],
        capture_output=True,
        text=True,
        timeout=PROBE_SECONDS,
        env=subprocess_env(),
    )
    assert proc.returncode == 0, (proc.returncode, proc.stderr[-2000:])
    assert "Traceback" not in proc.stderr
    lines = proc.stdout.strip().splitlines()
    assert len(lines) == 1, proc.stdout
    return lines[0]


# -- the hostile cases of the issue ---------------------------------------------


def test_a_chain_of_5000_fixed_links_is_refused_in_a_capped_process(tmp_path: Path) -> None:
    message = refused_in_subprocess(chain(5000), tmp_path)
    assert f"more than {urdf_check.MAX_LINKS} links (MAX_LINKS" in message


def test_1000_revolute_joints_are_refused_in_a_capped_process(tmp_path: Path) -> None:
    message = refused_in_subprocess(chain(1000, "revolute"), tmp_path)
    limit = urdf_check.MAX_MOVABLE_JOINTS
    assert f"more than {limit} movable joints (MAX_MOVABLE_JOINTS" in message


def test_100k_sibling_links_are_refused_in_a_capped_process(tmp_path: Path) -> None:
    started = time.monotonic()
    message = refused_in_subprocess(siblings(100_000), tmp_path)
    assert f"more than {urdf_check.MAX_LINKS} links (MAX_LINKS" in message
    assert time.monotonic() - started < PROBE_SECONDS


def test_a_deep_chain_within_the_link_count_is_refused_by_depth() -> None:
    depth = urdf_check.MAX_TREE_DEPTH
    message = refused(chain(depth + 1))
    assert (
        f"link 'l{depth + 1}' is more than {depth} joints from the root (MAX_TREE_DEPTH" in message
    )
    assert check_urdf_text(chain(depth)).tree_depth == depth  # non-vacuity: the limit itself


def test_more_movable_joints_than_allowed_are_refused() -> None:
    limit = urdf_check.MAX_MOVABLE_JOINTS
    assert f"more than {limit} movable joints" in refused(chain(limit + 1, "revolute"))
    assert check_urdf_text(chain(limit, "revolute")).movable_joints == limit


@pytest.mark.parametrize("axis", ["0 0 0", "0 0 1e300", "0 0 1e-300"])
def test_degenerate_axes_are_refused(axis: str) -> None:
    message = refused(planar('<axis xyz="0 0 1"/>', f'<axis xyz="{axis}"/>'))
    assert message.startswith("URDF <urdf text>: joint 'joint1' axis xyz: ")
    assert repr(axis) in message


@pytest.mark.parametrize("radius", ["nan", "-0.01", "inf", "-inf", "0", "1e-300", "NaN", "0x1p-3"])
def test_bad_collision_radii_are_refused(radius: str) -> None:
    message = refused(planar('<sphere radius="0.01"/>', f'<sphere radius="{radius}"/>'))
    assert message == (
        f"URDF <urdf text>: link 'link1' collision 'link1_cap0' sphere radius: {radius!r} "
        f"is not a finite positive number from {urdf_check.MIN_SIZE:g} to 1000 m"
    )


@pytest.mark.parametrize(
    ("old", "new", "element"),
    [
        ('<box size="1 1 1"/>', '<box size="1 nan 1"/>', "box size"),
        ('radius="0.01" length="1.0"', 'radius="0.01" length="-1"', "cylinder length"),
        ('<origin xyz="1 0 0"/><axis', '<origin xyz="1 inf 0"/><axis', "joint 'joint2' origin xyz"),
        ('rpy="0 1.5707963267948966 0"', 'rpy="0 nan 0"', "link 'link1' visual origin rpy"),
        ('<mass value="1"/>', '<mass value="nan"/>', "link 'link1' inertial mass value"),
        ('ixx="1e-4"', 'ixx="1e400"', "link 'link1' inertial inertia ixx"),
        ('effort="10"', 'effort="1_0"', "joint 'joint1' limit effort"),
        ('effort="10" velocity="0"', 'effort="10" velocity="nan"', "joint 'joint1' limit velocity"),
        ('<sphere radius="0.01"/>', '<mesh filename="x.stl" scale="1 0 1"/>', "mesh scale"),
    ],
)
def test_every_number_is_checked(old: str, new: str, element: str) -> None:
    if old.startswith("<box"):  # the arm has no box: give its visual one
        text = planar('<cylinder radius="0.02" length="1.0"/>', new)
    else:
        text = planar(old, new)
    message = refused(text, trusted="mesh" in new)  # the loader looks for the mesh first
    assert element in message and "is not" in message, message


def test_inverted_joint_limits_are_refused() -> None:
    text = planar('lower="-2.6179938779914944" upper="2.6179938779914944"', 'lower="1" upper="-1"')
    assert refused(text) == (
        "URDF <urdf text>: joint 'joint2' limit: lower 1 > upper -1 "
        "(a revolute joint needs lower <= upper)"
    )


CYCLE = (
    '<robot name="cycle"><link name="a"/><link name="b"/>'
    '<joint name="ab" type="fixed"><parent link="a"/><child link="b"/></joint>'
    '<joint name="ba" type="fixed"><parent link="b"/><child link="a"/></joint></robot>'
)


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        (planar('<child link="link2"/>', '<child link="nowhere"/>'), "child link 'nowhere' is not"),
        (planar('<link name="tip"/>', '<link name="link1"/>'), "two links named 'link1'"),
        (planar('name="joint3"', 'name="joint2"'), "two joints named 'joint2'"),
        (
            planar('<link name="tip"/>', '<link name="tip"/><link name="x"/>'),
            "2 root links ('base', 'x')",
        ),
        (planar('<child link="link1"/>', '<child link="base"/>'), "link 'base' is not connected"),
        (
            planar('<parent link="base"/>', '<parent link="link3"/>'),
            "link 'link1' is not connected",
        ),
        (CYCLE, "0 root links (every link has a parent joint: a cycle)"),
        (planar('<child link="link2"/>', '<child link="link1"/>'), "already the child of"),
        ("<!DOCTYPE robot [<!ENTITY a 'b'>]>" + PLANAR.split("?>", 1)[1], "DOCTYPE or ENTITY"),
        ("<robot" + "<a>" * 100, "cannot parse URDF"),
        ("<robot>" + "<a>" * 100 + "</a>" * 100 + "</robot>", "MAX_XML_DEPTH"),
        ('<mujoco name="x"/>', "the root element is 'mujoco', not 'robot'"),
    ],
)
def test_the_tree_must_be_one_tree(text: str, reason: str) -> None:
    assert reason in refused(text, trusted=True)
    assert reason in refused(text)  # the same through the untrusted loader


def test_the_text_size_is_capped() -> None:
    padding = "<!--" + "x" * urdf_check.MAX_URDF_CHARS + "-->"
    message = refused(PLANAR.replace("<robot", padding + "<robot", 1), trusted=True)
    assert "more than the 20971520 allowed (MAX_URDF_CHARS)" in message


def test_trusted_text_is_checked_too() -> None:
    """Trust lifts the checks on files and places, not the model's sanity."""
    text = planar('<sphere radius="0.01"/>', '<sphere radius="nan"/>')
    with pytest.raises(RobotError, match="sphere radius: 'nan'"):
        ftp.load_urdf_string(text, "tip", trusted=True)


# -- through the command line ---------------------------------------------------


TASK = """name = "{name}"
[robot]
urdf = "{robot}"
tip = "tip"
[task]
space = "xy"
duration = 10.0
steps = 20
[path]
kind = "polyline"
points = [[1.9319, -0.5176], [1.9319, 0.5176], [2.093, -0.6879], [1.4554, -0.3629], [1.58, -0.0648]]
closed = true
{obstacles}
[limits]
lower = [-100, -150, -150]
upper = [100, 150, 150]
"""

ENCLOSING = '[[obstacles]]\nkind = "sphere"\ncenter = [0.0, 0.0, 0.0]\nradius = 3.0'


def run_ftp(argv: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    """``python -m ftp.cli ARGV`` in ``cwd``: 2 GB address space, a timeout."""

    def cap() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (MEMORY_CAP, MEMORY_CAP))

    return subprocess.run(
        [*ftp_command(), *argv],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=cwd,
        env={**subprocess_env(), "FTP_THREADS": "1"},
        preexec_fn=cap,
    )


def test_ftp_info_refuses_a_5000_link_chain_in_one_line(tmp_path: Path) -> None:
    (tmp_path / "chain.urdf").write_text(chain(5000))
    task = tmp_path / "task.toml"
    task.write_text(TASK.format(name="chain", robot="chain.urdf", obstacles=""))
    proc = run_ftp(["info", str(task)], tmp_path)
    assert proc.returncode == 2, proc.stderr[-2000:]
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ftp: error: "), proc.stderr
    assert "[robot.urdf]" in lines[0] and "(MAX_LINKS" in lines[0]


def test_ftp_info_refuses_inverted_urdf_limits_with_exit_2(tmp_path: Path) -> None:
    """Before: exit 3 ("no posture is tolerant"). Non-vacuity: the arm as shipped gives 0."""
    inverted = planar(
        'lower="-1.7453292519943295" upper="1.7453292519943295"', 'lower="1" upper="0"'
    )
    for name, text in (("inverted", inverted), ("shipped", PLANAR)):
        (tmp_path / f"{name}.urdf").write_text(text)
        task = TASK.format(name=name, robot=f"{name}.urdf", obstacles="").split("[limits]")[0]
        (tmp_path / f"{name}.toml").write_text(task)
    code, _, err = run_captured(["info", tmp_path / "inverted.toml"])
    assert code == 2 and len(stderr_lines(err)) == 1 and err.startswith("ftp: error: "), err
    assert "joint 'joint1' limit: lower 1 > upper 0" in err
    code, _, err = run_captured(["info", tmp_path / "shipped.toml"])
    assert code == 0, err


def test_a_nan_radius_inside_an_enclosing_obstacle_gets_no_certificate(tmp_path: Path) -> None:
    """Before: ``fault_tolerant = true, certified = true``. Now exit 2 at load, nothing written.

    Non-vacuity: the same arm with its radii finite is in the obstacle everywhere
    (exit 3, no tolerant posture), so the obstacle is what the NaN hid.
    """
    (tmp_path / "nan.urdf").write_text(planar('radius="0.01"', 'radius="nan"', -1))
    (tmp_path / "finite.urdf").write_text(PLANAR)
    for name in ("nan", "finite"):
        task = TASK.format(name=name, robot=f"{name}.urdf", obstacles=ENCLOSING)
        (tmp_path / f"{name}.toml").write_text(task)
    proc = run_ftp(["plan", "nan.toml", "--out", "nan_out", "-q", "--no-figures"], tmp_path)
    assert proc.returncode == 2, proc.stderr[-2000:]
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ftp: error: "), proc.stderr
    assert "collision 'link1_shaft' cylinder radius: 'nan'" in lines[0]
    assert "certified" not in proc.stdout and not (tmp_path / "nan_out").exists()
    # the twin in-process, at 4 deg and not re-checked finer: no tolerant posture at all
    twin = ["plan", tmp_path / "finite.toml", "--out", tmp_path / "finite_out", "-q"]
    code, _, err = run_captured([*twin, "--no-figures", "--spacing", "4", "--no-refine"])
    assert code == 3, err[-2000:]
    assert "no fault-tolerant trajectory" in err


# -- non-vacuity: what ships passes ----------------------------------------------


def pinocchio_movable_joints(text: str) -> int:
    return int(pin.buildModelFromXML(text).njoints) - 1


@pytest.mark.parametrize("path", sorted(ROBOTS.glob("*.urdf")), ids=lambda p: p.name)
def test_shipped_urdfs_pass(path: Path) -> None:
    text = path.read_text()
    summary = check_urdf_text(text, str(path))
    assert summary.movable_joints == pinocchio_movable_joints(text)
    assert summary.links == text.count("<link ")
    assert summary.geometries == text.count("<collision") + text.count("<visual")


def test_the_planar_arm_is_counted_exactly() -> None:
    summary = check_urdf_text(PLANAR)
    assert summary == urdf_check.UrdfSummary(5, 4, 3, 4, 12)


@pytest.mark.parametrize(
    "path", sorted((ROBOTS / "rmms").glob("*.urdf.xacro")), ids=lambda p: p.name
)
def test_the_rmms_xacros_pass(path: Path) -> None:
    text = expand_xacro(path)
    summary = check_urdf_text(text, str(path))
    assert summary.movable_joints == pinocchio_movable_joints(text)
    assert summary.tree_depth >= summary.movable_joints


def test_an_example_robot_data_arm_passes() -> None:
    from example_robot_data.robots_loader import getModelPath

    relative = "ur_description/urdf/ur5_robot.urdf"
    path = Path(getModelPath(relative)) / relative
    text = path.read_text()
    summary = check_urdf_text(text, str(path))
    assert summary.movable_joints == 6 == pinocchio_movable_joints(text)
    robot = ftp.load_example_robot("ur5", "tool0")
    assert robot.n == 6


def test_a_mutated_shipped_robot_fails() -> None:
    """Non-vacuity: one number changed in the planar arm, the pre-scan refuses it."""
    check_urdf_text(PLANAR)
    with pytest.raises(RobotError, match="link 'link3' collision 'link3_cap1' sphere radius"):
        head, _, tail = PLANAR.rpartition('<sphere radius="0.01"/>')  # the last one
        check_urdf_text(head + '<sphere radius="-1"/>' + tail)


# -- the bounds: what passes loads, with finite geometry -------------------------


DOT = """<robot name="dot"><link name="base"/>
<link name="l1"><collision name="dot">
  <geometry><sphere radius="{radius!r}"/></geometry></collision></link>
<link name="l2"/><link name="tip"/>
<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
  <axis xyz="0 0 1"/>{limit}</joint>
<joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="1 0 0"/>
  <axis xyz="0 0 1"/>{limit}</joint>
<joint name="to_tip" type="fixed"><parent link="l2"/><child link="tip"/>
  <origin xyz="1 0 0"/></joint>
</robot>"""


@pytest.mark.parametrize(
    ("radius", "outside"),
    [
        (urdf_check.MIN_SIZE, urdf_check.MIN_SIZE / 2),
        (urdf_check.MAX_LENGTH, urdf_check.MAX_LENGTH * 2),
    ],
)
def test_spheres_at_the_size_bounds_have_exact_distances(radius: float, outside: float) -> None:
    """A ball of radius R at the origin, a unit ball at height 3R + 2: distance 2R + 1.

    And one at height 1 + R/2 overlaps it: coal sees the nanometre ball too.
    """
    text = DOT.format(radius=radius, limit=LIMIT)
    far = ftp.load_urdf_string(text, "tip", obstacles=[Sphere((0.0, 0.0, 3 * radius + 2), 1.0)])
    q = far.reference_posture
    assert far.world.obstacle_distance(q) == pytest.approx(2 * radius + 1, rel=1e-12)
    assert not far.world.collisions(q[None])[0]
    near = ftp.load_urdf_string(text, "tip", obstacles=[Sphere((0.0, 0.0, 1 + radius / 2), 1.0)])
    assert near.world.collisions(q[None])[0]
    beyond = refused(DOT.format(radius=outside, limit=LIMIT))
    assert f"link 'l1' collision 'dot' sphere radius: {repr(outside)!r} is not" in beyond


@pytest.mark.parametrize("norm", [urdf_check.MIN_AXIS_NORM, urdf_check.MAX_AXIS_NORM])
def test_axes_at_the_bounds_turn_like_the_unit_axis(norm: float) -> None:
    """Pinocchio normalises the axis: the kinematics are the unit axis's, to 1e-12."""
    axis = f"0 {0.6 * norm!r} {0.8 * norm!r}"
    scaled = ftp.load_urdf_string(planar('<axis xyz="0 0 1"/>', f'<axis xyz="{axis}"/>'), "tip")
    unit = ftp.load_urdf_string(planar('<axis xyz="0 0 1"/>', '<axis xyz="0 0.6 0.8"/>'), "tip")
    q_batch = np.random.default_rng(3).uniform(-1.5, 1.5, (20, 3))
    assert np.allclose(scaled.task_values(q_batch), unit.task_values(q_batch), atol=1e-12)
    assert np.allclose(
        scaled.tip_positions_world(q_batch), unit.tip_positions_world(q_batch), atol=1e-12
    )


def test_a_5_mb_file_is_scanned_within_seconds() -> None:
    """A URDF padded to 5 MB with ignored elements passes; a 5 MB hostile one is refused.

    The bound is the rule's ("refused within seconds"), not a speed figure: on a quiet machine the
    scan takes about 0.3 s, on a loaded CI runner about 1 s; the printed times are the measurement.
    """
    filler = (
        '<gazebo reference="link1">Gazebo/Grey, mu1 0.2, mu2 0.2, kp 1e6</gazebo>\n'  # 1 element
    )
    padded = PLANAR.replace("</robot>", filler * (5_000_000 // len(filler)) + "</robot>")
    assert len(padded) > 5_000_000 and padded.count("<gazebo ") < urdf_check.MAX_XML_ELEMENTS
    started = time.process_time()
    check_urdf_text(padded)
    passed = time.process_time() - started
    hostile = siblings(60_000)
    assert len(hostile) > 5_000_000
    started = time.process_time()
    with pytest.raises(RobotError, match="MAX_LINKS"):
        check_urdf_text(hostile)
    refused_after = time.process_time() - started
    print(
        f"\n5 MB pre-scan (CPU): passed in {passed:.3f} s, hostile refused in {refused_after:.3f} s"
    )
    assert passed < 5.0 and refused_after < 5.0


# -- fuzzing the planar arm -----------------------------------------------------


HOSTILE_NUMBERS = st.one_of(
    st.sampled_from(
        ["nan", "inf", "-inf", "1e300", "-1e300", "1e-300", "1e400", "0", "-0", "-1", "1e20"]
        + ["1e-7", "garbage", "", " ", "0x10", "1_0", "1e", ".", "--1", "1 2 3 4", "NaN"]
    ),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.text(max_size=12),
)
JOINT_TYPES = ["fixed", "continuous", "prismatic", "floating", "planar", "revolute", "", "x"]


@st.composite
def mutated_planar(draw: st.DrawFn) -> str:
    """The planar 3R arm with 1 to 4 numbers, elements or joint types mutated."""
    root = ElementTree.fromstring(PLANAR)
    for _ in range(draw(st.integers(1, 4))):
        elements = list(root.iter())[1:]
        numeric = [(e, k) for e in elements for k in e.attrib if k not in ("name", "link", "type")]
        action = draw(st.sampled_from(["number", "token", "delete", "duplicate", "type"]))
        if action in ("number", "token") and numeric:
            element, key = draw(st.sampled_from(numeric))
            value = draw(HOSTILE_NUMBERS)
            if action == "token":  # one component of a vector
                tokens = element.attrib[key].split() or [""]
                tokens[draw(st.integers(0, len(tokens) - 1))] = value
                value = " ".join(tokens)
            element.set(key, value)
        elif action in ("delete", "duplicate"):
            parents = {child: parent for parent in root.iter() for child in parent}
            element = draw(st.sampled_from(elements))
            if action == "delete":
                parents[element].remove(element)
            else:
                parents[element].append(copy.deepcopy(element))
        else:
            joints = [e for e in elements if e.tag == "joint"]
            draw(st.sampled_from(joints)).set("type", draw(st.sampled_from(JOINT_TYPES)))
    return ElementTree.tostring(root, encoding="unicode")


def assert_geometry_finite(robot: ftp.Robot) -> None:
    """Placements, shape sizes and obstacle distances of a loaded robot are finite."""
    for placement in robot.model.jointPlacements:
        assert np.all(np.isfinite(placement.homogeneous))
    for frame in robot.model.frames:
        assert np.all(np.isfinite(frame.placement.homogeneous))
    for model in (robot.world.collision_model, robot.visual_model):
        for geometry in model.geometryObjects:
            assert np.all(np.isfinite(geometry.placement.homogeneous))
            shape = geometry.geometry
            for attribute in ("radius", "halfLength", "halfSide"):
                if hasattr(shape, attribute):
                    size = np.asarray(getattr(shape, attribute), dtype=float)
                    assert np.all(np.isfinite(size)) and np.all(size > 0), (attribute, size)
    q = robot.reference_posture
    assert np.isfinite(robot.world.obstacle_distance(q))
    robot.world.collisions(q[None])


FUZZ = settings(
    max_examples=2000 if CI else 200,
    deadline=None,
    suppress_health_check=list(HealthCheck),
)


@FUZZ
@given(text=mutated_planar())
def test_mutated_robots_load_finite_or_raise_ftp_errors(text: str) -> None:
    obstacle = Sphere((0.0, 0.0, 0.0), 3.0)
    try:
        robot = ftp.load_urdf_string(text, "tip", obstacles=[obstacle])
    except FtpError as exc:
        assert "\n" not in str(exc)
        outcome = "refused by the pre-scan" if str(exc).startswith("URDF ") else type(exc).__name__
    else:
        assert_geometry_finite(robot)
        outcome = "robot"
    OUTCOMES[outcome] += 1
    event(outcome)


def teardown_module() -> None:
    """Print the fuzz outcomes by class (run with ``-s`` to see them)."""
    print("\nurdf fuzz outcomes:", dict(sorted(OUTCOMES.items())))
