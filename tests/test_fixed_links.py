"""Checks before work: a link no joint moves that lies in an obstacle is refused at build.

A pedestal fixed to the world (through two fixed joints) carries a planar 3R
chain. A table half-space through the pedestal collides at every posture: the
problem build refuses it in seconds, naming the link and the obstacle
(``obstacles[i]``), before any planning. Lowered below the pedestal the same
half-space is accepted; a moving link inside an obstacle at the neutral
posture is not this check's business. Every shipped task still builds.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from conftest import TASKS, run_captured, stderr_lines

import ftp
from ftp.exceptions import TaskFileError
from ftp.model.obstacles import Box, HalfSpace, Sphere
from ftp.planner.verdict import StepCauses, causes_text

_LINK = """  <link name="link{i}">
    <collision><origin xyz="0.15 0 0"/><geometry><box size="0.3 0.04 0.04"/></geometry></collision>
  </link>
  <joint name="joint{i}" type="revolute">
    <parent link="{parent}"/><child link="link{i}"/><origin xyz="{x} 0 {z}"/>
    <axis xyz="0 0 1"/><limit lower="-2.9" upper="2.9" effort="10" velocity="2"/>
  </joint>
"""

#: World -> base -> pedestal (fixed joints: no joint moves the pedestal, a box
#: spanning z in [0, 0.5] m), then a planar 3R chain at z = 0.6 m along x.
URDF = (
    '<?xml version="1.0"?>\n<robot name="pedestal3r">\n'
    '  <link name="world"/>\n  <link name="base"/>\n'
    '  <joint name="world_to_base" type="fixed"><parent link="world"/><child link="base"/>'
    "</joint>\n"
    '  <link name="pedestal">\n'
    '    <collision><origin xyz="0 0 0.25"/><geometry><box size="0.2 0.2 0.5"/></geometry>'
    "</collision>\n  </link>\n"
    '  <joint name="base_to_pedestal" type="fixed"><parent link="base"/>'
    '<child link="pedestal"/></joint>\n'
    + _LINK.format(i=1, parent="pedestal", x=0.0, z=0.6)
    + _LINK.format(i=2, parent="link1", x=0.3, z=0.0)
    + _LINK.format(i=3, parent="link2", x=0.3, z=0.0)
    + '  <link name="tip"/>\n'
    '  <joint name="tip_joint" type="fixed"><parent link="link3"/><child link="tip"/>'
    '<origin xyz="0.3 0 0"/></joint>\n</robot>\n'
)

TASK = """\
name = "pedestal"
[robot]
urdf = "pedestal3r.urdf"
tip = "tip"
[task]
space = "xy"
duration = 2.0
steps = 10
clearance = {clearance}
[path]
kind = "polyline"
points = [[0.6, -0.05], [0.6, 0.05]]
closed = false
[[obstacles]]
name = "lamp"
kind = "sphere"
center = [-1.0, -1.0, 2.0]
radius = 0.1
{obstacle}
"""

TABLE = """[[obstacles]]
name = "table"
kind = "halfspace"
point = [0.0, 0.0, {height}]
normal = [0.0, 0.0, 1.0]"""

#: A box around link2 at the neutral posture (q = 0: the chain along +x at z = 0.6).
CRATE = """[[obstacles]]
name = "crate"
kind = "box"
center = [0.45, 0.0, 0.6]
size = [0.1, 0.1, 0.1]"""


def write_task(tmp_path: Path, obstacle: str, clearance: float = 0.01) -> Path:
    (tmp_path / "pedestal3r.urdf").write_text(URDF)
    path = tmp_path / "pedestal.toml"
    path.write_text(TASK.format(obstacle=obstacle, clearance=clearance))
    return path


def test_a_table_through_the_pedestal_is_refused_at_build_in_seconds(tmp_path: Path) -> None:
    task = ftp.load_task(write_task(tmp_path, TABLE.format(height=0.2)))
    clock = time.perf_counter()
    with pytest.raises(TaskFileError) as caught:
        ftp.PlanningProblem.from_task(task)
    assert time.perf_counter() - clock < 10.0
    error = caught.value
    assert error.field == "obstacles[1]"  # the table, after the lamp
    assert "link 'pedestal' is fixed to the base" in error.reason
    assert "lies inside obstacle 'table' at every posture" in error.reason
    assert "move the obstacle (a half-space: lower its point), or move the robot's base" in (
        error.reason
    )
    assert "shrink" not in error.reason


def test_within_the_clearance_only_is_refused_and_said_so(tmp_path: Path) -> None:
    # the pedestal's bottom face is z = 0: a plane 5 mm below is within 10 mm, not inside
    task = ftp.load_task(write_task(tmp_path, TABLE.format(height=-0.005), clearance=0.01))
    with pytest.raises(TaskFileError) as caught:
        ftp.PlanningProblem.from_task(task)
    assert caught.value.field == "obstacles[1]"
    assert "lies within the clearance (0.01 m) of obstacle 'table'" in caught.value.reason
    # the same plane with a clearance of 1 mm: 5 mm away is clear of it
    clear = ftp.load_task(write_task(tmp_path, TABLE.format(height=-0.005), clearance=0.001))
    assert ftp.PlanningProblem.from_task(clear).robot.n == 3


def test_the_table_lowered_below_the_pedestal_is_accepted(tmp_path: Path) -> None:
    task = ftp.load_task(write_task(tmp_path, TABLE.format(height=-0.05)))
    problem = ftp.PlanningProblem.from_task(task)
    assert problem.robot.world.fixed_contacts() == []
    # non-vacuity: the pedestal's lowest point (z = 0) is 5 cm above the plane
    assert problem.robot.world.obstacle_distance(np.zeros(3)) == pytest.approx(0.05, abs=1e-9)


def test_a_moving_link_inside_an_obstacle_is_not_refused(tmp_path: Path) -> None:
    task = ftp.load_task(write_task(tmp_path, CRATE))
    problem = ftp.PlanningProblem.from_task(task)  # accepted: link2 moves out of it
    world = problem.robot.world
    neutral = pin.neutral(problem.robot.model)
    assert world.in_collision(neutral)  # the crate does hold link2 at the neutral posture
    _, hits = world.collision_causes(neutral[None])
    assert hits[:, 0].tolist() == [False, True]  # the crate, not the lamp
    assert world.fixed_contacts() == []
    assert not world.in_collision(np.array([1.5, 0.0, 0.0]))  # swung away: free


def test_the_pipeline_refuses_it_before_planning(tmp_path: Path) -> None:
    from ftp.pipeline import build_problem

    task = ftp.load_task(write_task(tmp_path, TABLE.format(height=0.2)))
    with pytest.raises(TaskFileError, match=r"link 'pedestal'.*obstacle 'table'"):
        build_problem(task)
    with pytest.raises(TaskFileError, match=r"link 'pedestal'.*obstacle 'table'"):
        ftp.plan(task)


def test_ftp_info_refuses_it_with_one_line_and_exit_2(tmp_path: Path) -> None:
    path = write_task(tmp_path, TABLE.format(height=0.2))
    proc = subprocess.run(
        [sys.executable, "-m", "ftp.cli", "info", str(path)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 2, proc.stderr
    lines = stderr_lines(proc.stderr)
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("ftp: error:") and "[obstacles[1]]" in lines[0]
    assert "link 'pedestal'" in lines[0] and "obstacle 'table'" in lines[0]
    assert proc.stdout == ""
    # non-vacuity: lowered, the same task is described (exit 0)
    path.write_text(TASK.format(obstacle=TABLE.format(height=-0.05), clearance=0.01))
    code, out, _ = run_captured(["info", path])
    assert code == 0 and "n = 3" in out


@pytest.mark.parametrize("task", sorted(TASKS.glob("*.toml")), ids=lambda p: p.stem)
def test_no_shipped_task_is_refused(task: Path) -> None:
    problem = ftp.PlanningProblem.from_task(ftp.load_task(task))
    assert problem.robot.world.fixed_contacts() == []


def test_remedies_fit_the_kind() -> None:
    table = HalfSpace(point=(0, 0, 0), normal=(0, 0, 2), name="table")
    ceiling = HalfSpace(point=(0, 0, 2), normal=(0, 0, -1), name="ceiling")
    wall = HalfSpace(point=(1, 0, 0), normal=(-1, 0, 0), name="wall")
    assert (
        table.remedy("obstacle 'table'") == "move obstacle 'table' (a half-space: lower its point)"
    )
    assert ceiling.remedy("it") == "move it (a half-space: raise its point)"
    assert wall.remedy("it") == "move it (a half-space: move its point against its normal)"
    for solid in (Sphere(center=(0, 0, 0), radius=1), Box(center=(0, 0, 0), size=(1, 1, 1))):
        assert solid.remedy("it") == "move or shrink it"


def test_causes_text_says_what_moves_a_half_space() -> None:
    cause = StepCauses(
        joint="joint1",
        step=3,
        samples=10,
        tolerant=0,
        limits=0,
        limits_by_joint={},
        obstacles={"table": 10, "post": 10},
        self_collision=0,
        singular=0,
    )
    remedies = {"table": "move obstacle 'table' (a half-space: lower its point)"}
    text = causes_text([cause], 0.01, remedies)
    assert "move obstacle 'table' (a half-space: lower its point)" in text
    assert "move or shrink obstacle 'post'" in text  # not in remedies: the default
    assert "shrink obstacle 'table'" not in text
    assert "move or shrink obstacle 'table'" in causes_text([cause], 0.01)


WALL = """[[obstacles]]
name = "wall"
kind = "halfspace"
point = [0.0, 0.3, 0.0]
normal = [0.0, -1.0, 0.0]"""


def test_a_blocking_half_space_gets_advice_to_move_it(tmp_path: Path) -> None:
    # the planar 3R's path runs to y = 0.5, into the wall (solid y >= 0.3)
    from test_diagnosis import planar_task

    path = planar_task(tmp_path, "wall", WALL)
    plan = ftp.solve(ftp.PlanningProblem.from_task(ftp.load_task(path)), refine=False)
    assert plan.blocking is not None
    message = plan.blocking.message
    assert "obstacle 'wall' " in message
    assert "move obstacle 'wall' (a half-space: move its point against its normal)" in message
    assert "shrink obstacle 'wall'" not in message
