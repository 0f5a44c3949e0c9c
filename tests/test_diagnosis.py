"""Diagnoses that say why: structurally intolerable failures, and what empties F_j.

An iiwa-like arm (spherical shoulder, elbow, spherical wrist) with a pose
task cannot tolerate an elbow failure anywhere: ``ftp info`` says so and
``ftp plan`` exits 3 with that reason before any sweep. When a task has no
fault-tolerant trajectory for other reasons, the blocking message gives the
share of the preimage lost to each cause (limits, each obstacle by name,
self-collision, the singularity floor, the alternate trajectories) and what
could help.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from conftest import TASKS, run_captured, stderr_lines

import ftp
from ftp.diagnosis import structural_losses
from ftp.self_collision import CACHE_ENV

LINK = """  <link name="{name}">
    <collision><origin xyz="0 0 {half}"/>
      <geometry><cylinder radius="0.04" length="{length}"/></geometry></collision>
  </link>
"""
JOINT = """  <joint name="{name}" type="revolute">
    <parent link="{parent}"/><child link="{child}"/>
    <origin xyz="0 0 {offset}"/><axis xyz="{axis}"/>
    <limit lower="-2.9" upper="2.9" effort="10" velocity="2"/>
  </joint>
"""

#: (joint, axis, offset along z from the previous joint [m], link length [m])
IIWA = [
    ("a1", "0 0 1", 0.34, 0.05),
    ("a2", "0 1 0", 0.0, 0.05),  # a1, a2, a3 meet: a spherical shoulder
    ("a3", "0 0 1", 0.0, 0.4),
    ("a4", "0 1 0", 0.4, 0.05),  # the elbow
    ("a5", "0 0 1", 0.0, 0.4),
    ("a6", "0 1 0", 0.4, 0.05),  # a5, a6, a7 meet: a spherical wrist
    ("a7", "0 0 1", 0.0, 0.05),
]


def iiwa_urdf() -> str:
    """A 7R arm of the iiwa's structure, with cylinder collision geometry."""
    parts = ['<?xml version="1.0"?>\n<robot name="iiwa_like">\n  <link name="base"/>\n']
    parent = "base"
    for name, axis, offset, length in IIWA:
        child = f"link_{name}"
        parts.append(LINK.format(name=child, half=length / 2, length=length))
        parts.append(JOINT.format(name=name, parent=parent, child=child, offset=offset, axis=axis))
        parent = child
    parts.append('  <link name="tip"/>\n')
    parts.append(
        '  <joint name="tip_joint" type="fixed"><parent link="link_a7"/><child link="tip"/>'
        '<origin xyz="0 0 0.126"/></joint>\n</robot>\n'
    )
    return "".join(parts)


IIWA_TASK = """\
name = "iiwa-pose"
[robot]
urdf = "iiwa.urdf"
tip = "tip"
[task]
space = "pose"
rpy_deg = [180, 0, 0]
duration = 2.0
steps = 10
[path]
kind = "polyline"
points = [[0.4, -0.05, 0.45], [0.4, 0.05, 0.45]]
"""


@pytest.fixture(autouse=True)
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "cache"))


@pytest.fixture()
def iiwa_task(tmp_path: Path) -> Path:
    (tmp_path / "iiwa.urdf").write_text(iiwa_urdf())
    path = tmp_path / "iiwa.toml"
    path.write_text(IIWA_TASK)
    return path


def test_locking_the_iiwa_elbow_is_structurally_intolerable(iiwa_task: Path) -> None:
    robot = ftp.load_task(iiwa_task).build_robot()
    losses = structural_losses(robot)
    assert [(x.joint, x.directions) for x in losses] == [("a4", 1)]
    assert losses[0].largest_sigma_min < 1e-9
    # the same arm in xyz: every failure can be tolerated somewhere
    task = ftp.load_task(iiwa_task)
    from dataclasses import replace

    position = replace(task, space="xyz", rotation_tool_world=None).build_robot()
    assert structural_losses(position) == []


def test_info_says_no_path_can_tolerate_it(iiwa_task: Path) -> None:
    code, out, err = run_captured(["info", iiwa_task])
    assert code == 0, err
    lines = [line for line in out.splitlines() if "locking" in line]
    assert len(lines) == 1
    assert "locking a4 leaves this arm unable to move in 1 task direction anywhere" in lines[0]
    assert "at every one of 200 random postures" in lines[0]
    assert lines[0].endswith("no path can tolerate an a4 failure in space pose")


def test_plan_stops_up_front_with_exit_3(iiwa_task: Path, tmp_path: Path) -> None:
    clock = time.perf_counter()
    code, out, err = run_captured(["plan", iiwa_task, "--out", tmp_path / "out", "-q"])
    elapsed = time.perf_counter() - clock
    lines = stderr_lines(err)
    assert code == 3, err
    assert len(lines) == 1 and "no fault-tolerant trajectory exists" in lines[0]
    assert "locking a4 leaves this arm unable to move in 1 task direction anywhere" in lines[0]
    assert elapsed < 20


@pytest.mark.parametrize("name", ["panda_pose", "rmms_circle", "planar3r_paredis"])
def test_no_joint_is_structurally_intolerable_on_shipped_arms(name: str) -> None:
    robot = ftp.load_task(TASKS / f"{name}.toml").build_robot()
    assert structural_losses(robot) == []
    code, out, _ = run_captured(["info", TASKS / f"{name}.toml"])
    assert code == 0 and "no joint's failure is structurally intolerable" in out


def test_a_near_singular_arm_is_not_flagged() -> None:
    """The check is not a threshold on small sigma: an offset of 1 mm keeps a4 tolerable."""
    text = iiwa_urdf().replace(
        '<origin xyz="0 0 0.4"/><axis xyz="0 1 0"/>',
        '<origin xyz="0.001 0 0.4"/><axis xyz="0 1 0"/>',
    )
    assert text != iiwa_urdf()
    robot = ftp.load_urdf_string(text, "tip", space="pose")
    assert structural_losses(robot) == []
    assert np.isfinite(robot.n)
