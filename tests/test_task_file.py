"""Task files: every malformed input is one TaskFileError naming the file and field."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import ROOT, SHIPPED

import ftp

URDF = ROOT / "robots" / "planar3r.urdf"

ROBOT_SOURCES = ["urdf", "xacro", "model"]
TASK_SPACES = ["xy", "xyz", "axis", "pose"]
PATH_KINDS = ["polyline", "circle"]
OBSTACLE_KINDS = ["sphere", "cylinder", "box", "halfspace"]
TOP_KEYS = sorted(
    ["name", "robot", "task", "path", "obstacles", "limits", "planner", "controller", "failures"]
)

# The sections of a valid task, like the shipped one but with an absolute URDF path.
SECTIONS: dict[str, str] = {
    "top": 'name = "case"\n',
    "robot": f'[robot]\nurdf = "{URDF.as_posix()}"\ntip = "tip"\n',
    "task": '[task]\nspace = "xy"\nduration = 10.0\nsteps = 200\n',
    "path": (
        '[path]\nkind = "polyline"\n'
        "points = [[1.9319, -0.5176], [1.9319, 0.5176], [2.093, -0.6879], "
        "[1.4554, -0.3629], [1.58, -0.0648]]\n"
        "closed = true\n"
    ),
    "obstacles": (
        '[[obstacles]]\nkind = "cylinder"\ncenter = [0.7, 0.0, 0.0]\nradius = 0.2\n'
        "axis = [0.0, 0.0, 1.0]\nlength = 1.0\n"
    ),
    "limits": "[limits]\nlower = [-100, -150, -150]\nupper = [100, 150, 150]\n",
    "planner": "",
}


def task_text(**overrides: str | None) -> str:
    """The valid task with some sections replaced (``None`` removes a section)."""
    sections = dict(SECTIONS)
    for key, value in overrides.items():
        assert key in sections, key
        sections[key] = value or ""
    return "\n".join(s for s in sections.values() if s)


def write_task(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


# (id, section overrides, expected field(s), expected choices or None)
CASES: list[tuple[str, dict[str, Any], str | tuple[str, ...], list[str] | None]] = [
    ("missing_robot_table", {"robot": None}, "robot", None),
    ("missing_tip", {"robot": f'[robot]\nurdf = "{URDF.as_posix()}"\n'}, "robot.tip", None),
    (
        "urdf_not_found",
        {"robot": '[robot]\nurdf = "no_such_robot.urdf"\ntip = "tip"\n'},
        "robot.urdf",
        None,
    ),
    (
        "two_robot_sources",
        {"robot": f'[robot]\nurdf = "{URDF.as_posix()}"\nmodel = "panda"\ntip = "tip"\n'},
        ("robot", "robot.urdf", "robot.model"),
        ROBOT_SOURCES,
    ),
    (
        "unknown_robot_source",
        {"robot": '[robot]\nsdf = "planar3r.sdf"\ntip = "tip"\n'},
        ("robot", "robot.urdf", "robot.sdf"),
        ROBOT_SOURCES,
    ),
    (
        "unknown_space",
        {"task": '[task]\nspace = "xz"\nduration = 10.0\n'},
        "task.space",
        TASK_SPACES,
    ),
    (
        "negative_duration",
        {"task": '[task]\nspace = "xy"\nduration = -1.0\n'},
        "task.duration",
        None,
    ),
    (
        "steps_not_integer",
        {"task": '[task]\nspace = "xy"\nduration = 10.0\nsteps = 2.5\n'},
        "task.steps",
        None,
    ),
    (
        "unknown_path_kind",
        {"path": '[path]\nkind = "spline"\npoints = [[1.9, 0.0], [1.5, 0.0]]\n'},
        "path.kind",
        PATH_KINDS,
    ),
    (
        "points_3d_for_xy",
        {"path": '[path]\nkind = "polyline"\npoints = [[1.9, 0.0, 0.0], [1.5, 0.0, 0.0]]\n'},
        "path.points",
        None,
    ),
    (
        "one_point",
        {"path": '[path]\nkind = "polyline"\npoints = [[1.9, 0.0]]\n'},
        "path.points",
        None,
    ),
    (
        "unknown_obstacle_kind",
        {"obstacles": '[[obstacles]]\nkind = "cone"\ncenter = [0.7, 0.0, 0.0]\n'},
        "obstacles[0].kind",
        OBSTACLE_KINDS,
    ),
    (
        "obstacle_missing_radius",
        {"obstacles": '[[obstacles]]\nkind = "sphere"\ncenter = [0.7, 0.0, 0.0]\n'},
        "obstacles[0].radius",
        None,
    ),
    (
        "obstacle_negative_radius",
        {
            "obstacles": (
                '[[obstacles]]\nkind = "sphere"\ncenter = [0.7, 0.0, 0.0]\nradius = -0.2\n'
            )
        },
        "obstacles[0].radius",
        None,
    ),
    (
        "limits_lengths_differ",
        {"limits": "[limits]\nlower = [-100, -150, -150]\nupper = [100, 150]\n"},
        ("limits.upper", "limits.lower", "limits"),
        None,
    ),
    (
        "limits_wrong_joint_count",
        {"limits": "[limits]\nlower = [-100, -150]\nupper = [100, 150]\n"},
        ("limits.lower", "limits.upper", "limits"),
        None,
    ),
    (
        "upper_not_above_lower",
        {"limits": "[limits]\nlower = [-100, -150, -150]\nupper = [100, -150, 150]\n"},
        "limits.upper",
        None,
    ),
    (
        "start_named_posture",
        {"task": '[task]\nspace = "xy"\nduration = 10.0\nstart = "home"\n'},
        "task.start",
        None,
    ),
    (
        "start_not_numbers",
        {"task": '[task]\nspace = "xy"\nduration = 10.0\nstart = [0, "a", 0]\n'},
        "task.start",
        None,
    ),
    ("unknown_top_level_key", {"top": 'name = "case"\ncolour = "red"\n'}, "colour", TOP_KEYS),
    (
        "velocity_limit_zero",
        {"limits": "[limits]\nvelocity_deg_s = 0\n"},
        "limits.velocity_deg_s",
        None,
    ),
    (
        "velocity_limit_negative_entry",
        {"limits": "[limits]\nvelocity_deg_s = [90, -1, 90]\n"},
        "limits.velocity_deg_s",
        None,
    ),
    (
        "velocity_limit_not_a_number",
        {"limits": '[limits]\nvelocity_deg_s = "fast"\n'},
        "limits.velocity_deg_s",
        None,
    ),
    (
        "velocity_limit_wrong_joint_count",
        {"limits": "[limits]\nvelocity_deg_s = [90, 90]\n"},
        "limits.velocity_deg_s",
        None,
    ),
    (
        "unknown_limits_key",
        {"limits": "[limits]\nacceleration = 3\n"},
        "limits.acceleration",
        ["acceleration_deg_s2", "lower", "upper", "velocity_deg_s"],
    ),
    (
        "acceleration_limit_wrong_joint_count",
        {"limits": "[limits]\nacceleration_deg_s2 = [90, 90]\n"},
        "limits.acceleration_deg_s2",
        None,
    ),
    (
        "duration_word_not_shortest",
        {"task": '[task]\nspace = "xy"\nduration = "fast"\n'},
        "task.duration",
        ["shortest"],
    ),
    (
        "unknown_planner_key",
        {"planner": "[planner]\nspacing_deg = 1.0\nfrobnicate = 3\n"},
        "planner.frobnicate",
        sorted(ftp.PlannerSettings.names()),
    ),
    (
        # m = 3 = n: the planar 3R arm has no redundancy for a 3-D position task.
        "xyz_space_without_redundancy",
        {
            "task": '[task]\nspace = "xyz"\nduration = 10.0\n',
            "path": (
                '[path]\nkind = "polyline"\n'
                "points = [[1.9, -0.5, 0.0], [1.9, 0.5, 0.0], [1.5, 0.0, 0.0]]\n"
                "closed = true\n"
            ),
        },
        "task.space",
        None,
    ),
]


@pytest.mark.parametrize(
    ("overrides", "fields", "choices"),
    [pytest.param(o, f, c, id=i) for i, o, f, c in CASES],
)
def test_bad_task_file(
    tmp_path: Path,
    request: pytest.FixtureRequest,
    overrides: dict[str, Any],
    fields: str | tuple[str, ...],
    choices: list[str] | None,
) -> None:
    name = request.node.callspec.id + ".toml"
    path = write_task(tmp_path, name, task_text(**overrides))
    with pytest.raises(ftp.TaskFileError) as info:
        ftp.load_task(path).build_robot()  # the robot file is read here
    exc = info.value
    assert isinstance(exc, ftp.FtpError)
    expected = (fields,) if isinstance(fields, str) else fields
    assert exc.field in expected, f"field {exc.field!r}, expected one of {expected}: {exc}"
    assert name in str(exc)
    assert exc.file is not None and Path(exc.file).name == name
    if choices is not None:
        assert exc.choices is not None, str(exc)
        assert sorted(exc.choices) == sorted(choices)
        for choice in choices:
            assert choice in str(exc)


def test_unknown_tip_frame_lists_frames(tmp_path: Path) -> None:
    robot = f'[robot]\nurdf = "{URDF.as_posix()}"\ntip = "flange"\n'
    path = write_task(tmp_path, "unknown_tip.toml", task_text(robot=robot))
    with pytest.raises(ftp.TaskFileError) as info:
        ftp.load_task(path).build_robot()  # the robot file is read here
    exc = info.value
    assert exc.field == "robot.tip"
    message = str(exc)
    assert "unknown_tip.toml" in message
    assert "flange" in message
    for frame in ("tip", "link3", "joint3"):
        assert frame in message


def test_relative_urdf_path_is_resolved_against_task_file(tmp_path: Path) -> None:
    sub = tmp_path / "tasks"
    sub.mkdir()
    rel = os.path.relpath(URDF, sub)
    robot = f'[robot]\nurdf = "{Path(rel).as_posix()}"\ntip = "tip"\n'
    task = ftp.load_task(write_task(sub, "relative.toml", task_text(robot=robot)))
    assert Path(task.robot.location) == URDF.resolve()


def test_not_toml(tmp_path: Path) -> None:
    path = write_task(tmp_path, "garbage.toml", "this is = = not [ toml\n")
    with pytest.raises(ftp.TaskFileError) as info:
        ftp.load_task(path).build_robot()  # the robot file is read here
    assert info.value.field == "file"
    assert "garbage.toml" in str(info.value)


def test_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "nowhere.toml"
    with pytest.raises(ftp.TaskFileError) as info:
        ftp.load_task(path).build_robot()  # the robot file is read here
    assert info.value.field == "file"
    assert "nowhere.toml" in str(info.value)


def test_malformed_urdf(tmp_path: Path) -> None:
    broken = tmp_path / "broken.urdf"
    broken.write_text('<?xml version="1.0"?>\n<robot name="broken"><link name="a">\n')
    robot = '[robot]\nurdf = "broken.urdf"\ntip = "tip"\n'
    path = write_task(tmp_path, "broken_urdf.toml", task_text(robot=robot))
    with pytest.raises(ftp.FtpError) as info:
        ftp.load_task(path).build_robot()  # the robot file is read here
    assert "broken_urdf.toml" in str(info.value)
    assert "broken.urdf" in str(info.value)


def test_shipped_task_loads() -> None:
    task = ftp.load_task(SHIPPED)
    assert task.space == "xy"
    assert task.steps == 200
    assert task.duration == pytest.approx(10.0)
    assert len(task.obstacles) == 1
    assert task.settings == ftp.PlannerSettings()
    np.testing.assert_allclose(np.rad2deg(task.lower), [-100, -150, -150])
    np.testing.assert_allclose(np.rad2deg(task.upper), [100, 150, 150])


def test_planner_table_is_read(tmp_path: Path) -> None:
    text = SHIPPED.read_text().replace(
        'urdf = "../robots/planar3r.urdf"', f'urdf = "{URDF.as_posix()}"'
    )
    text += "\n[planner]\nspacing_deg = 1.0\n"
    task = ftp.load_task(write_task(tmp_path, "with_planner.toml", text))
    assert task.settings.spacing_deg == pytest.approx(1.0)
    assert task.settings.seeds == ftp.PlannerSettings().seeds


# Postures of the paper's Section 5 example [deg] and the path times they sit at [s].
PAPER_POSTURES = [
    ("a", (45.0, -60.0, -60.0), (0.0, 10.0)),
    ("d", (13.95, -104.48, 104.48), (0.0, 10.0)),
    ("e", (-75.0, 60.0, 60.0), (0.0, 10.0)),
    ("f", (-43.95, 104.48, -104.48), (0.0, 10.0)),
    ("b", (75.0, -60.0, -60.0), (2.68,)),
    ("c", (61.52, -75.52, -75.52), (7.68,)),
]


@pytest.mark.parametrize(
    ("posture", "times"), [pytest.param(q, t, id=k) for k, q, t in PAPER_POSTURES]
)
def test_shipped_path_passes_paper_postures(
    planar_task: ftp.Task, posture: tuple[float, ...], times: tuple[float, ...]
) -> None:
    robot = planar_task.build_robot()
    tip = robot.tip_position_world(np.deg2rad(np.array(posture)))[:2]
    for t in times:
        target = planar_task.path.position(t)
        assert np.linalg.norm(tip - target) < 1e-3, (t, tip, target)


@pytest.mark.parametrize("urdf_name", ["broken.urdf", "frame_arm.urdf", "limits_arm.urdf"])
def test_malformed_urdf_field_is_the_robot_source(tmp_path: Path, urdf_name: str) -> None:
    # The field must not depend on words that happen to occur in the file's path.
    (tmp_path / urdf_name).write_text('<robot name="broken"><link name="a">\n')
    robot = f'[robot]\nurdf = "{urdf_name}"\ntip = "tip"\n'
    path = write_task(tmp_path, "malformed.toml", task_text(robot=robot))
    with pytest.raises(ftp.TaskFileError) as info:
        ftp.load_task(path).build_robot()  # the robot file is read here
    assert info.value.field == "robot.urdf", str(info.value)


def test_an_unknown_tip_frame_lists_the_frames_once(tmp_path: Path) -> None:
    text = SHIPPED.read_text().replace('"../robots/', f'"{ROOT}/robots/')
    task = write_task(tmp_path, "tip.toml", text.replace('tip = "tip"', 'tip = "nope"'))
    with pytest.raises(ftp.TaskFileError) as info:
        ftp.PlanningProblem.from_task(ftp.load_task(task))
    message = str(info.value)
    assert "[robot.tip] unknown frame 'nope' (valid: " in message
    assert message.count("(valid:") == 1 and "tip" in info.value.choices


def test_an_invalid_urdf_is_reported_at_its_own_line(tmp_path: Path) -> None:
    urdf = tmp_path / "bad.urdf"
    urdf.write_text(
        '<robot name="x">\n<link name="a"/>\n<link name="b"/>\n'
        '<joint name="j" type="revolute"><parent link="a"/><child link="b"/>'
        '<axis xyz="0 0 1"/></joint>\n</robot>\n'
    )
    text = SHIPPED.read_text()
    text = text.replace(text.split("urdf = ", 1)[1].split("\n", 1)[0], f'"{urdf}"')
    task = write_task(tmp_path, "bad.toml", text)
    with pytest.raises(ftp.TaskFileError) as info:
        ftp.PlanningProblem.from_task(ftp.load_task(task))
    message = str(info.value)
    assert "does not specify limits" in message and "(the joint 'j' at line 4)" in message
    assert ".cpp" not in message  # urdfdom's own source lines are not the user's


def test_limits_of_the_wrong_length_name_the_field_once(tmp_path: Path) -> None:
    text = SHIPPED.read_text().replace('"../robots/', f'"{ROOT}/robots/')
    lower = [line for line in text.splitlines() if line.startswith("lower")][0]
    upper = [line for line in text.splitlines() if line.startswith("upper")][0]
    text = text.replace(lower, "lower = [-90, -90]").replace(upper, "upper = [90, 90]")
    task = write_task(tmp_path, "limits.toml", text)
    with pytest.raises(ftp.TaskFileError) as info:
        ftp.PlanningProblem.from_task(ftp.load_task(task))
    message = str(info.value)
    assert "[limits.lower] must have shape (3,) (one per joint), got (2,)" in message
    assert message.count("limits.lower") == 1


def test_a_long_dotted_key_is_refused_before_the_toml_parser(tmp_path: Path) -> None:
    """Python's TOML parser is quadratic in a dotted key's parts: 100k parts are refused first."""
    path = tmp_path / "dotted.toml"
    path.write_text(".".join(["a"] * 100_000) + " = 1\n")
    with pytest.raises(ftp.TaskFileError, match="a dotted key of more than 64 parts"):
        ftp.load_task(path)
    path.write_text(".".join(["a"] * 5) + " = 1\n")  # non-vacuity: a short one is parsed
    with pytest.raises(ftp.TaskFileError, match=r"\[a\] unknown key"):
        ftp.load_task(path)
    path.write_text('x = "' + ".".join(["a"] * 100_000) + '"\n')  # dots inside a string: no key
    with pytest.raises(ftp.TaskFileError, match=r"\[x\] unknown key"):
        ftp.load_task(path)


def test_a_task_file_nested_too_deep_is_refused() -> None:
    from ftp.tables import nesting_depth

    assert nesting_depth({"a": [[1]]}, 8) == 3  # by hand: table, array, array
    assert nesting_depth(1, 8) == 0 and nesting_depth([], 8) == 1
    assert nesting_depth([[[[[[[[[[]]]]]]]]]], 8) == 9  # counting stops past the limit
