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

import json
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import TASKS, run_captured, stderr_lines

import ftp
from ftp.model.self_collision import CACHE_ENV
from ftp.planner.structure import structural_losses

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

    from ftp.model.task_space import Position

    position = replace(task, task_space=Position()).build_robot()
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


PLANAR = """\
name = "{name}"
[robot]
urdf = "{urdf}"
tip = "tip"
[task]
space = "xy"
duration = 2.0
steps = 20
[path]
kind = "polyline"
points = [[1.9, -0.5], [1.9, 0.5]]
{extra}
[planner]
spacing_deg = 2.0
"""
#: A post on the path's midpoint: every posture there puts a link through it.
POST = """[[obstacles]]
name = "post"
kind = "cylinder"
center = [1.9, 0.0, 0.0]
radius = 0.1
axis = [0.0, 0.0, 1.0]
length = 1.0"""
#: joint1 within [-30, -10] deg: most of the first steps' preimages lie outside.
NARROW = """[limits]
lower = [-30, -150, -150]
upper = [-10, 150, 150]"""


def planar_task(tmp_path: Path, name: str, extra: str) -> Path:
    path = tmp_path / f"{name}.toml"
    urdf = (TASKS.parent / "robots" / "planar3r.urdf").as_posix()
    path.write_text(PLANAR.format(name=name, urdf=urdf, extra=extra))
    return path


def totals(causes: list, joint: str) -> dict[str, float]:
    """Shares of one joint's causes over its examined steps."""
    mine = [c for c in causes if c.joint == joint]
    samples = sum(c.samples for c in mine)
    out = {
        key: sum(getattr(c, key) for c in mine) / samples
        for key in ("limits", "self_collision", "singular", "landed_intolerant")
    }
    for c in mine:
        for name, count in c.obstacles.items():
            out[f"obstacle {name}"] = out.get(f"obstacle {name}", 0.0) + count / samples
    return out


def test_an_obstacle_that_blocks_is_named_with_its_share(tmp_path: Path) -> None:
    task = planar_task(tmp_path, "post", POST)
    out = tmp_path / "out"
    code, _, err = run_captured(["plan", task, "--out", out, "-q", "--no-figures"])
    assert code == 3, err
    assert "obstacle 'post' " in err and "Could help: move or shrink obstacle 'post'" in err
    assert "widen the limits" not in err
    summary = json.loads((out / "summary.json").read_text())
    causes = summary["blocking"]["causes"]
    assert causes and {c["joint"] for c in causes} == {"joint1", "joint2", "joint3"}
    plan = ftp.solve(ftp.PlanningProblem.from_task(ftp.load_task(task)), refine=False)
    assert plan.blocking is not None
    shares = totals(plan.blocking.causes, "joint1")
    assert shares["obstacle post"] > 0.4 and shares["limits"] == 0.0
    # at the post itself (the last empty step), every sample touches it
    last = max(plan.blocking.empty_steps)
    at_post = [c for c in plan.blocking.causes if c.step == last]
    assert at_post and all(c.obstacles["post"] == c.samples for c in at_post)
    # before it, the failure is tolerated locally but lands where the post blocks
    assert shares["landed_intolerant"] > 0.3


def test_limits_that_block_are_named_with_the_joint(tmp_path: Path) -> None:
    task = planar_task(tmp_path, "narrow", NARROW)
    code, _, err = run_captured(["plan", task, "--out", tmp_path / "out", "-q", "--no-figures"])
    assert code == 3, err
    assert "Could help: widen the limits of joint1" in err and "obstacle" not in err
    plan = ftp.solve(ftp.PlanningProblem.from_task(ftp.load_task(task)), refine=False)
    assert plan.blocking is not None
    for joint in plan.blocking.blocking_joints:
        shares = totals(plan.blocking.causes, joint)
        assert shares["limits"] > 0.8
    c = plan.blocking.causes[0]
    assert max(c.limits_by_joint, key=c.limits_by_joint.get) == "joint1"
    # the counts are those of the sweep: a sample in F_j has none of the causes
    assert all(c.tolerant <= c.samples - c.limits for c in plan.blocking.causes)


def test_batch_reports_it_as_none_without_a_sweep(iiwa_task: Path, tmp_path: Path) -> None:
    import csv

    clock = time.perf_counter()
    code, _, err = run_captured(["batch", iiwa_task, "--out", tmp_path / "out", "-q"])
    assert code == 3, err
    (row,) = list(csv.DictReader(open(tmp_path / "out" / "batch.csv")))
    assert row["found"] == row["fault_tolerant"] == "false"
    assert "locking a4 leaves this arm unable to move in 1 task direction" in row["error"]
    assert time.perf_counter() - clock < 20


def test_the_python_api_stops_up_front_too(iiwa_task: Path) -> None:
    """ftp.plan (and ftp.solve under it) give the structural verdict without a sweep."""
    plan = ftp.plan(ftp.load_task(iiwa_task))
    assert not plan.found and not plan.fault_tolerant and not plan.certified
    assert plan.trajectory is None and plan.sets == [] and plan.alternate_steps == 0
    assert plan.blocking is not None and plan.blocking.blocking_joints == ["a4"]
    assert "no path can tolerate an a4 failure" in plan.blocking.message
    assert set(plan.timings) == {"structure"}
    summary = plan.summary()  # no sets: empty per-step lists, not an IndexError
    assert summary["preimage_samples_per_step"] == [] and summary["max_regions"] == 0
    assert summary["tolerant_per_joint_step"] == {name: [] for name in plan.joint_names}
    assert summary["blocking"]["joints"] == ["a4"]
