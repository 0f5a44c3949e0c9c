"""Robot files are untrusted by default: the probes of issue 12 through the real CLI.

A xacro or URDF named by a task file (or by a result directory's
``task.json``) must not run code, read the environment or files outside its
folder, or hang: each probe gives exit 2, one ``ftp: error:`` line, no
traceback, no marker file, nothing written, within seconds. Each refusal has
its accepted twin (non-vacuity), ``trusted`` really unlocks full xacro, and
the restricted evaluator agrees with Python's own arithmetic.
"""

from __future__ import annotations

import math
import shutil
import struct
import time
from pathlib import Path

import pytest
from conftest import ROBOTS, TASKS, run_captured, stderr_lines
from hypothesis import given, settings
from hypothesis import strategies as st

import ftp
from ftp.model.loaders import MAX_MESH_BYTES, expand_xacro
from ftp.model.xacro_safe import MAX_MAGNITUDE, XacroRefused, evaluate

SECONDS = 15.0  # every refusal, in-process (the expansion budget is 10 s; most take < 1 s)

ARM = """<?xml version="1.0"?>
<robot name="probe" xmlns:xacro="http://www.ros.org/wiki/xacro">
  {head}
  <xacro:property name="size" value="{size}"/>
  <link name="base"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="10"/></joint>
  <link name="l1">
    <visual><geometry><box size="${{size}} 0.1 0.1"/></geometry></visual>
    {geometry}
  </link>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><axis xyz="0 0 1"/>
    <origin xyz="1 0 0"/><limit lower="-3" upper="3" effort="1" velocity="10"/></joint>
  <link name="l2"/>
  <joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/><axis xyz="0 0 1"/>
    <origin xyz="1 0 0"/><limit lower="-3" upper="3" effort="1" velocity="10"/></joint>
  <link name="l3"/>
  <joint name="to_tip" type="fixed"><parent link="l3"/><child link="tip"/>
    <origin xyz="1 0 0"/></joint>
  <link name="tip"/>
</robot>
"""

TASK = """[robot]
{source} = "{robot}"
tip = "tip"
{extra}
[task]
space = "xy"
duration = 1.0
steps = 6
[path]
kind = "circle"
center = [1.8, 0.0]
radius = 0.2
"""


def mesh_geometry(filename: str) -> str:
    return f'<collision><geometry><mesh filename="{filename}"/></geometry></collision>'


def write_stl(path: Path) -> None:
    """A binary STL of one small tetrahedron."""
    v = [(0, 0, 0), (0.05, 0, 0), (0, 0.05, 0), (0, 0, 0.05)]
    faces = [(0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3)]
    data = b"\0" * 80 + struct.pack("<I", len(faces))
    for f in faces:
        data += struct.pack("<3f", 0, 0, 0)
        for i in f:
            data += struct.pack("<3f", *v[i])
        data += b"\0\0"
    path.write_bytes(data)


def fan_out(levels: int) -> str:
    """Macros each calling the one below twice: 2**levels elements."""
    macros = ['<xacro:macro name="m0"><gazebo/></xacro:macro>']
    macros += [
        f'<xacro:macro name="m{i}"><xacro:m{i - 1}/><xacro:m{i - 1}/></xacro:macro>'
        for i in range(1, levels + 1)
    ]
    return "\n".join(macros) + f"<xacro:m{levels}/>"


class Layout:
    """``tmp/a/b/robot.urdf.xacro`` (the robot's folder ``a/b``) and ``tmp/task.toml``."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.folder = root / "a" / "b"
        self.folder.mkdir(parents=True)
        self.marker = root / "marker"
        self.out = root / "out"
        (root / "outside.xacro").write_text(
            '<robot xmlns:xacro="http://www.ros.org/wiki/xacro"><link name="o"/></robot>'
        )
        write_stl(root / "x.stl")  # outside the robot's folder
        (self.folder / "x").mkdir()

    def robot(
        self, source: str = "xacro", head: str = "", size: str = "0.5", geometry: str = ""
    ) -> Path:
        text = ARM.format(head=head, size=size, geometry=geometry)
        if source == "urdf":
            text = text.replace("${size}", size)
            path = self.folder / "robot.urdf"
        else:
            path = self.folder / "robot.urdf.xacro"
        path.write_text(text)
        return path

    def task(self, robot: Path, extra: str = "") -> Path:
        source = "urdf" if robot.suffix == ".urdf" else "xacro"
        path = self.root / "task.toml"
        path.write_text(TASK.format(source=source, robot=robot.relative_to(self.root), extra=extra))
        return path


def code_probe(marker: Path) -> str:
    return (
        "${python.vars(python.tuple.mro()[1])['__getattribute__'](xacro.tokenize, "
        f"'__globals__')['os'].system('touch {marker}')}}"
    )


def refused(argv: list[object], layout: Layout, *names: str) -> str:
    """Run the CLI; check the refusal; return the one error line."""
    clock = time.perf_counter()
    code, out, err = run_captured([str(a) for a in argv])
    elapsed = time.perf_counter() - clock
    lines = stderr_lines(err)
    assert code == 2, (code, out, err)
    assert "Traceback" not in err + out
    errors = [line for line in lines if line.startswith("ftp: error:")]
    assert len(errors) == 1 and len(lines) == 1, lines
    assert not layout.marker.exists()
    assert not layout.out.exists()
    assert elapsed < SECONDS, elapsed
    for name in names:
        assert name in errors[0], (name, errors[0])
    return errors[0]


def accepted(argv: list[object]) -> str:
    code, out, err = run_captured([str(a) for a in argv])
    assert code == 0, (code, out, err)
    return out


@pytest.fixture
def layout(tmp_path: Path) -> Layout:
    return Layout(tmp_path)


# -- code, environment, files and hangs in xacro expressions ----------------

PAYLOADS = {
    "python": None,  # code_probe(marker)
    "env": "$(env HOME)",
    "optenv": "$(optenv HOME x)",
    "load_yaml": "${xacro.load_yaml('/etc/hostname')}",
    "load_yaml_bare": "${load_yaml('/etc/hostname')}",
    "dotify": "${xacro.dotify(dict(a=1))}",
    "huge_power": "${9**9**9}",
    "huge_string": "${'a' * 1000000000}",
    "attribute": "${(0.5).real}",
}


def payload(name: str, layout: Layout) -> str:
    return code_probe(layout.marker) if name == "python" else str(PAYLOADS[name])


@pytest.mark.parametrize("name", sorted(PAYLOADS))
@pytest.mark.parametrize("command", ["info", "plan"])
def test_expression_probes_are_refused(name: str, command: str, layout: Layout) -> None:
    robot = layout.robot(size=payload(name, layout))
    task = layout.task(robot)
    argv = [command, task] + (
        ["--out", layout.out, "-q", "--no-figures"] if command == "plan" else []
    )
    line = refused(argv, layout, str(robot))
    assert "safe mode" in line


def test_the_code_probe_runs_when_trusted(layout: Layout) -> None:
    """Non-vacuity: the same file creates the marker once trusted (the probe is real)."""
    robot = layout.robot(size=code_probe(layout.marker))
    _, _, err = run_captured(["info", str(layout.task(robot)), "--trust-robot-files"])
    assert layout.marker.exists()
    assert f"ftp: robot file {robot} expanded with full xacro (trusted)" in err


def test_macro_fan_out_is_stopped_within_seconds(layout: Layout) -> None:
    robot = layout.robot(head=fan_out(30))
    refused(["info", layout.task(robot)], layout, str(robot), "budget")
    small = layout.robot(head=fan_out(4))  # 16 elements: fine
    assert expand_xacro(small).count("<gazebo/>") == 16
    accepted(["info", layout.task(small)])


def test_doubling_strings_are_stopped(layout: Layout) -> None:
    """Properties doubling a string, then many elements using it: refused, not built."""
    chain = '<xacro:property name="p0" value="ab"/>' + "".join(
        f'<xacro:property name="p{i}" value="${{p{i - 1}}}${{p{i - 1}}}"/>' for i in range(1, 19)
    )
    use = '<gazebo name="${p18}"/>'  # 512 KiB each
    robot = layout.robot(head=chain + use * 2000)
    refused(["info", layout.task(robot)], layout, str(robot), "characters (budget)")
    quadruple = '<xacro:property name="q" value="${p18}${p18}${p18}${p18}"/><gazebo name="${q}"/>'
    longer = layout.robot(head=chain + quadruple)
    refused(["info", layout.task(longer)], layout, str(longer), "string longer than")
    small = layout.robot(head=chain + use * 5)
    assert expand_xacro(small).count("ab" * 2**18) == 5


def test_deep_macro_nesting_is_refused(layout: Layout) -> None:
    chain = "".join(f'<xacro:macro name="c{i}"><xacro:c{i + 1}/></xacro:macro>' for i in range(200))
    robot = layout.robot(head=chain + '<xacro:macro name="c200"/><xacro:c0/>')
    refused(["info", layout.task(robot)], layout, str(robot), "budget")


def test_safe_expressions_are_accepted(layout: Layout) -> None:
    """The math robot files use: arithmetic, functions, conditionals, args, namespaces."""
    head = (
        '<xacro:arg name="scale" default="2"/>'
        '<xacro:property name="a" value="${radians(30) * $(arg scale)}"/>'
        '<xacro:property name="b" value="${math.sqrt(0.25) if a &gt; 0 and not a &lt; 0 else 1}"/>'
    )
    robot = layout.robot(head=head, size="${max(b, abs(-0.1)) + floor(pi) - 3}")
    text = expand_xacro(robot)
    assert 'size="0.5 0.1 0.1"' in text
    accepted(["info", layout.task(robot)])


# -- files outside the robot's folder ---------------------------------------


INCLUDES = {
    "absolute": ("/etc/passwd", "/etc/passwd"),
    "dotdot": ("../../outside.xacro", "outside.xacro"),
    "glob": ("../../*.xacro", "outside.xacro"),
}


@pytest.mark.parametrize("name", sorted(INCLUDES))
def test_includes_outside_the_folder_are_refused(name: str, layout: Layout) -> None:
    filename, shown = INCLUDES[name]
    robot = layout.robot(head=f'<xacro:include filename="{filename}"/>')
    line = refused(["info", layout.task(robot)], layout, str(robot), shown)
    assert "outside" in line


def test_includes_inside_the_folder_are_accepted(layout: Layout) -> None:
    (layout.folder / "parts").mkdir()
    shutil.copy(layout.root / "outside.xacro", layout.folder / "parts" / "inside.xacro")
    (layout.folder / "parts" / "props.xacro").write_text(
        '<robot xmlns:xacro="http://www.ros.org/wiki/xacro">'
        '<xacro:property name="width" value="0.25"/></robot>'
    )
    head = (
        '<xacro:include filename="parts/inside.xacro"/>'
        '<xacro:include filename="parts/props.xacro" ns="props"/>'
    )
    robot = layout.robot(head=head, size="${2 * props.width}")
    text = expand_xacro(robot)
    assert '<link name="o"/>' in text and 'size="0.5 0.1 0.1"' in text


def test_an_include_symlinked_outside_is_refused(layout: Layout) -> None:
    (layout.folder / "link.xacro").symlink_to(layout.root / "outside.xacro")
    robot = layout.robot(head='<xacro:include filename="link.xacro"/>')
    refused(["info", layout.task(robot)], layout, str(robot), "link.xacro", "outside")


MESHES = {
    "file_url": "file:///etc/passwd",
    "shadow": "file:///etc/shadow",
    "absolute": "/etc/passwd",
    "dotdot": "../../x.stl",
    "package_dotdot": "package://x/../../../x.stl",
    "symlink": "link.stl",
}


@pytest.mark.parametrize("source", ["urdf", "xacro"])
@pytest.mark.parametrize("name", sorted(MESHES))
def test_meshes_outside_the_folder_are_refused(name: str, source: str, layout: Layout) -> None:
    if name == "shadow" and not Path("/etc/shadow").exists():
        pytest.skip("no /etc/shadow here")
    (layout.folder / "link.stl").symlink_to(layout.root / "x.stl")
    robot = layout.robot(source, geometry=mesh_geometry(MESHES[name]))
    line = refused(["info", layout.task(robot)], layout, str(robot), MESHES[name])
    assert "outside" in line


@pytest.mark.parametrize("source", ["urdf", "xacro"])
def test_meshes_inside_the_folder_are_accepted(source: str, layout: Layout) -> None:
    (layout.folder / "meshes").mkdir()
    write_stl(layout.folder / "meshes" / "t.stl")
    (layout.folder / "inside.stl").symlink_to(layout.folder / "meshes" / "t.stl")
    geometry = mesh_geometry("meshes/t.stl") + mesh_geometry("inside.stl")
    robot = layout.robot(source, geometry=geometry)
    accepted(["info", layout.task(robot)])
    robot_text = ftp.load_task(layout.task(robot)).build_robot().urdf_text
    assert robot_text is not None and robot_text.count("<mesh") == 2


@pytest.mark.parametrize("source", ["urdf", "xacro"])
def test_package_dirs_of_the_task_are_known(source: str, layout: Layout) -> None:
    package = layout.root / "pkgs" / "mypkg" / "meshes"
    package.mkdir(parents=True)
    write_stl(package / "t.stl")
    robot = layout.robot(source, geometry=mesh_geometry("package://mypkg/meshes/t.stl"))
    refused(["info", layout.task(robot)], layout, str(robot), "package://mypkg/meshes/t.stl")
    accepted(["info", layout.task(robot, 'package_dirs = ["pkgs"]')])
    if source == "xacro":  # $(find) of a listed package, too
        found = layout.robot(geometry=mesh_geometry("$(find mypkg)/meshes/t.stl"))
        refused(["info", layout.task(found)], layout, "unknown package 'mypkg'")
        accepted(["info", layout.task(found, 'package_dirs = ["pkgs"]')])


@pytest.mark.parametrize("source", ["urdf", "xacro"])
def test_example_robot_data_is_a_known_package(source: str, layout: Layout) -> None:
    mesh = "package://example-robot-data/robots/panda_description/meshes/collision/link0.stl"
    robot = layout.robot(source, geometry=mesh_geometry(mesh))
    accepted(["info", layout.task(robot)])
    escape = "package://example-robot-data/robots/../.."  # its parent directory
    robot = layout.robot(source, geometry=mesh_geometry(escape))
    refused(["info", layout.task(robot)], layout, str(robot), "outside")


def test_a_missing_package_dir_is_a_task_error(layout: Layout) -> None:
    robot = layout.robot()
    refused(["info", layout.task(robot, 'package_dirs = ["nope"]')], layout, "robot.package_dirs")


@pytest.mark.parametrize("source", ["urdf", "xacro"])
def test_a_huge_mesh_is_refused_unread(source: str, layout: Layout) -> None:
    big = layout.folder / "big.stl"
    with big.open("wb") as fh:  # sparse: 96 MB on paper, nothing on disk
        fh.truncate(96 * 2**20)
    robot = layout.robot(source, geometry=mesh_geometry("big.stl"))
    line = refused(["info", layout.task(robot)], layout, str(robot), "big.stl", "96.0 MB")
    assert f"{MAX_MESH_BYTES / 2**20:g} MB" in line


def test_a_huge_robot_file_is_refused_unread(layout: Layout) -> None:
    robot = layout.robot(source="urdf")
    with robot.open("ab") as fh:
        fh.truncate(64 * 2**20)
    refused(["info", layout.task(robot)], layout, str(robot), "MB")


# -- result directories: verify and view reload the robot safely ------------


@pytest.fixture
def planned(layout: Layout) -> tuple[Layout, Path, Path]:
    """A plan of a benign xacro arm (its result directory, its robot file)."""
    robot = layout.robot()
    task = layout.task(robot)
    result = layout.root / "result"
    code, out, err = run_captured(
        ["plan", task, "--out", result, "-q", "--no-figures", "--no-certify"]
    )
    assert code == 0, (out, err)
    return layout, result, robot


@pytest.mark.parametrize("name", ["python", "env", "huge_power"])
@pytest.mark.parametrize("command", ["verify", "view"])
def test_verify_and_view_never_reload_the_robot_file(
    name: str, command: str, planned: tuple[Layout, Path, Path]
) -> None:
    """Untrusted, a result directory's robot is its own robot.urdf: a robot file
    swapped for a hostile one afterwards is not even read."""
    layout, result, robot = planned
    robot.write_text(ARM.format(head="", size=payload(name, layout), geometry=""))
    refused(["info", layout.task(robot)], layout, str(robot))  # the file is hostile now
    page = layout.root / "page.html"
    argv = [command, result, "-q", "--no-figures"]
    if command == "view":
        argv = [command, result, "--html", page]
    code, out, err = run_captured([str(a) for a in argv])
    assert code == 0 and "Traceback" not in err, (code, out, err)
    assert not layout.marker.exists()
    assert (result / "verify.json").exists() if command == "verify" else page.exists()


def test_trusted_in_task_json_does_not_unlock_trust(planned: tuple[Layout, Path, Path]) -> None:
    """Plan a python-only construct trusted; reloading the directory needs the flag again."""
    layout, _, robot = planned
    robot.write_text(ARM.format(head="", size="${len('abcde') / 10}", geometry=""))
    task = layout.task(robot)
    refused(["info", task], layout, "name 'len' is not defined")  # safe mode refuses it
    result = layout.root / "trusted"
    code, _, err = run_captured(
        ["plan", task, "--out", result, "-q", "--no-figures", "--no-certify", "--trust-robot-files"]
    )
    assert code == 0 and "(trusted)" in err, err
    assert '"trusted": true' in (result / "task.json").read_text()
    assert 'size="0.5 0.1 0.1"' in (result / "robot.urdf").read_text()  # really expanded
    # reloading with the flag expands the robot file again, in full xacro...
    code, _, err = run_captured(["verify", result, "-q", "--no-figures", "--trust-robot-files"])
    assert code != 2 and "(trusted)" in err, err
    # ...without it nothing is expanded (robot.urdf is read as data), and the
    # trusted record of task.json does not make the robot file be read trusted
    robot.write_text(ARM.format(head="", size=code_probe(layout.marker), geometry=""))
    code, _, err = run_captured(["verify", result, "-q", "--no-figures"])
    assert code != 2 and "(trusted)" not in err and not layout.marker.exists(), err


def test_trusted_in_the_task_file_unlocks_full_xacro(layout: Layout) -> None:
    robot = layout.robot(size="${len('abcde') / 10}")
    refused(["info", layout.task(robot)], layout, "name 'len' is not defined")
    code, out, err = run_captured(["info", str(layout.task(robot, "trusted = true"))])
    assert code == 0, err
    assert stderr_lines(err) == [f"ftp: robot file {robot} expanded with full xacro (trusted)"]


# -- the shipped robots expand identically in safe mode ----------------------


@pytest.mark.parametrize("name", ["rmms_table2.urdf.xacro", "rmms_5dof.urdf.xacro"])
@pytest.mark.parametrize("args", [None, {"limit_deg": "90"}])
def test_shipped_xacros_expand_identically(
    name: str, args: dict[str, str] | None, capsys: pytest.CaptureFixture[str]
) -> None:
    path = ROBOTS / "rmms" / name
    safe = expand_xacro(path, args)
    assert safe == expand_xacro(path, args, trusted=True)
    assert "(trusted)" in capsys.readouterr().err
    assert "<joint" in safe and "${" not in safe


@pytest.mark.parametrize(
    "task", ["rmms_circle.toml", "rmms5_circle.toml", "planar3r_paredis.toml", "panda_pose.toml"]
)
def test_shipped_tasks_load_in_safe_mode(task: str) -> None:
    loaded = ftp.load_task(TASKS / task)
    assert not loaded.robot.trusted
    safe = loaded.build_robot()
    from dataclasses import replace

    trusted = replace(loaded, robot=replace(loaded.robot, trusted=True)).build_robot()
    assert safe.urdf_text == trusted.urdf_text
    assert safe.joint_names == trusted.joint_names
    assert safe.model.nq == trusted.model.nq
    assert safe.visual_model.ngeoms == trusted.visual_model.ngeoms


# -- the restricted evaluator against Python --------------------------------

NAMES = {"pi": math.pi, "x": 1.5, "k": 3}
FUNCTIONS = {
    "sin": math.sin,
    "cos": math.cos,
    "atan2": math.atan2,
    "sqrt": math.sqrt,
    "radians": math.radians,
    "floor": math.floor,
    "abs": abs,
    "min": min,
    "max": max,
}


def _leaf() -> st.SearchStrategy[str]:
    return st.one_of(
        st.integers(-20, 20).map(str),
        st.floats(-1e6, 1e6, allow_nan=False).map(repr),
        st.sampled_from(sorted(NAMES)),
        st.sampled_from(["True", "False"]),
    )


def _extend(inner: st.SearchStrategy[str]) -> st.SearchStrategy[str]:
    binary = st.tuples(inner, st.sampled_from(["+", "-", "*", "/", "//", "%"]), inner).map(
        lambda t: f"({t[0]} {t[1]} {t[2]})"
    )
    power = st.tuples(inner, st.integers(-3, 3)).map(lambda t: f"({t[0]}) ** {t[1]}")
    compare = st.tuples(inner, st.sampled_from(["<", "<=", "==", "!=", ">", ">="]), inner).map(
        lambda t: f"({t[0]} {t[1]} {t[2]})"
    )
    logic = st.tuples(inner, st.sampled_from(["and", "or"]), inner).map(
        lambda t: f"({t[0]} {t[1]} {t[2]})"
    )
    unary = st.tuples(st.sampled_from(["-", "not "]), inner).map(lambda t: f"({t[0]}{t[1]})")
    ifexp = st.tuples(inner, inner, inner).map(lambda t: f"({t[0]} if {t[1]} else {t[2]})")
    call1 = st.tuples(st.sampled_from(["sin", "cos", "sqrt", "radians", "floor", "abs"]), inner)
    call2 = st.tuples(st.sampled_from(["atan2", "min", "max"]), inner, inner)
    return st.one_of(
        binary,
        power,
        compare,
        logic,
        unary,
        ifexp,
        call1.map(lambda t: f"{t[0]}({t[1]})"),
        call2.map(lambda t: f"{t[0]}({t[1]}, {t[2]})"),
    )


EXPRESSIONS = st.recursive(_leaf(), _extend, max_leaves=8)


def _lookup(name: str) -> object:
    from ftp.model.xacro_safe import SAFE_FUNCTIONS

    if name in NAMES:
        return NAMES[name]
    return SAFE_FUNCTIONS[name]


@settings(max_examples=400, deadline=None)
@given(EXPRESSIONS)
def test_the_evaluator_agrees_with_python(expression: str) -> None:
    try:
        expected = eval(expression, {"__builtins__": {}, **NAMES, **FUNCTIONS})  # noqa: S307 - the oracle
    except (ArithmeticError, ValueError, TypeError):
        expected = None
    out_of_range = (
        expected is None or isinstance(expected, complex) or not abs(expected) <= MAX_MAGNITUDE
    )
    try:
        got = evaluate(expression, _lookup)
    except XacroRefused as exc:
        assert out_of_range or "out of range" in str(exc), (expression, expected, exc)
        return
    assert not out_of_range, (expression, expected, got)
    assert got == expected and type(got) is type(expected), (expression, expected, got)


@pytest.mark.parametrize(
    "expression",
    [
        "x.__class__",
        "(1).real",
        "[1, 2][0]",
        "'abc'[0]",
        "(lambda: 1)()",
        "[i for i in range(3)]",
        "python.len('a')",
        "__import__('os')",
        "sin",
        "sin(x=1)",
        "9 ** 9 ** 9",
        "pow(10, 400)",
        "round(5, -10 ** 9)",
        "int('9' * 5)",
        "1e308 * 10",
        "'a' * 3",
        "'%s' % 1",
        "1 if x in 'abc' else 2",
        "-(" * 150 + "1" + ")" * 150,
        "1 +" * 3000 + "1",
    ],
)
def test_the_evaluator_refuses(expression: str) -> None:
    with pytest.raises(XacroRefused):
        evaluate(expression, _lookup)


def test_the_evaluator_accepts_what_robot_files_write() -> None:
    assert evaluate("-k * pi / 180", _lookup) == -3 * math.pi / 180
    assert evaluate("'joint_' + str(k)", _lookup) == "joint_3"
    assert evaluate("x if k > 2 else 0", _lookup) == 1.5
    assert evaluate("2 ** 10", _lookup) == 1024


def test_a_namespaced_mesh_is_checked_too(tmp_path: Path) -> None:
    """urdfdom ignores XML namespaces, so ``<mesh xmlns=...>`` is a mesh to check."""
    from ftp.exceptions import RobotError
    from ftp.model.loaders import load_urdf_string

    urdf = (ROBOTS / "planar3r.urdf").read_text()
    hostile = urdf.replace(
        "</robot>",
        '<link name="x"><collision><geometry><mesh xmlns="urn:x" filename="/etc/passwd"/>'
        "</geometry></collision></link></robot>",
    )
    with pytest.raises(RobotError, match="mesh '/etc/passwd' resolves to /etc/passwd, outside"):
        load_urdf_string(hostile, "tip", package_dirs=[str(tmp_path)], space="xy")
    load_urdf_string(urdf, "tip", package_dirs=[str(tmp_path)], space="xy")  # the plain one loads


@pytest.mark.parametrize(
    "declaration", ["<!DOCTYPE robot [<!ENTITY a 'aaaa'>]>", "<!ENTITY a 'b'>"]
)
def test_a_dtd_is_refused(declaration: str, tmp_path: Path) -> None:
    """Entities expand a small file into gigabytes; robot files need none."""
    from ftp.exceptions import RobotError
    from ftp.model.loaders import load_urdf_string

    urdf = (ROBOTS / "planar3r.urdf").read_text()
    head, sep, rest = urdf.partition("<robot")
    with pytest.raises(RobotError, match="DOCTYPE or ENTITY"):
        load_urdf_string(head + declaration + "\n" + sep + rest, "tip", space="xy")


def test_visual_meshes_are_checked_again_when_a_viewer_reads_them(layout: Layout) -> None:
    """The visual geometry is parsed on first use; its meshes are checked again then.

    A mesh that was fine at load and is replaced by a huge file before a
    viewer asks is refused (one RobotError naming it), not parsed.
    """
    (layout.folder / "meshes").mkdir()
    write_stl(layout.folder / "meshes" / "v.stl")
    visual = '<visual><geometry><mesh filename="meshes/v.stl"/></geometry></visual>'
    robot_file = layout.robot("urdf", geometry=visual)
    robot = ftp.load_task(layout.task(robot_file)).build_robot()
    fine = ftp.load_task(layout.task(robot_file)).build_robot().visual_model
    assert any(g.meshPath.endswith("v.stl") for g in fine.geometryObjects)  # parsed, on use
    with (layout.folder / "meshes" / "v.stl").open("wb") as fh:  # sparse: 96 MB on paper
        fh.truncate(96 * 2**20)
    with pytest.raises(ftp.RobotError, match=r"v\.stl.*96\.0 MB"):
        _ = robot.visual_model
