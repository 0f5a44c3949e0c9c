"""Self-collision pairs for any URDF: from an SRDF, or computed and cached.

A URDF or xacro arm without an SRDF gets the pairs MoveIt's setup assistant
would keep (every pair on different links minus adjacent, default, always and
never in collision over random postures), computed once per robot content
and cached; ``[robot] srdf`` names an SRDF whose ``disable_collisions``
remove pairs; ``ftp info`` says how many pairs there are and where they came
from.
"""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from conftest import ROBOTS, run_captured, stderr_lines

import ftp
from ftp.exceptions import TaskFileError
from ftp.model.loaders import load_example_robot, load_urdf, load_urdf_string
from ftp.model.self_collision import (
    CACHE_ENV,
    candidate_pairs,
    sampled_pairs,
)

TASK = """\
name = "selfcol"
[robot]
urdf = "{urdf}"
tip = "tip"
{extra}
[task]
space = "xy"
duration = 1.0
steps = 5
[path]
kind = "circle"
center = [1.6, 0.0]
radius = 0.5
"""

SRDF = """<?xml version="1.0"?>
<robot name="planar4r">
  <disable_collisions link1="link1" link2="link3" reason="Never"/>
  {more}
</robot>
"""


@pytest.fixture(autouse=True)
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A fresh cache directory for every test (``$FTP_CACHE_DIR``)."""
    directory = tmp_path / "cache"
    monkeypatch.setenv(CACHE_ENV, str(directory))
    return directory


def robot_dir(tmp_path: Path) -> Path:
    """A folder with a copy of ``planar4r.urdf``."""
    folder = tmp_path / "robot"
    folder.mkdir()
    shutil.copy(ROBOTS / "planar4r.urdf", folder / "planar4r.urdf")
    return folder


def write_task(folder: Path, extra: str = "") -> Path:
    path = folder / "task.toml"
    path.write_text(TASK.format(urdf="planar4r.urdf", extra=extra))
    return path


def joints_of(robot: ftp.Robot) -> list[tuple[int, int]]:
    objects = robot.world.collision_model.geometryObjects
    index = {o.name: o for o in objects}
    return [
        (int(index[a].parentJoint), int(index[b].parentJoint))
        for a, b in robot.world.self_collision_pairs
    ]


def test_plain_urdf_gets_self_pairs_in_info(tmp_path: Path, cache: Path) -> None:
    task = write_task(robot_dir(tmp_path))
    code, out, err = run_captured(["info", task])
    assert code == 0, err
    line = [x for x in out.splitlines() if x.startswith("self-collision")]
    assert len(line) == 1
    count = int(line[0].split()[1])
    assert count > 0
    assert "computed from 3000 random postures" in line[0] and str(cache) in line[0]


def test_adjacent_links_are_never_kept() -> None:
    robot = load_urdf(ROBOTS / "planar4r.urdf", "tip")
    model = robot.model
    pairs = joints_of(robot)
    assert pairs
    for a, b in pairs:
        assert a != b and model.parents[a] != b and model.parents[b] != a
    # non-vacuity: Pinocchio's all-pairs set has adjacent pairs, the filter removes them
    geometry = robot.world.collision_model.copy()
    geometry.removeAllCollisionPairs()
    geometry.addAllCollisionPairs()
    objects = geometry.geometryObjects
    adjacent = [
        p
        for p in geometry.collisionPairs
        if {model.parents[objects[p.first].parentJoint], objects[p.first].parentJoint}
        & {model.parents[objects[p.second].parentJoint], objects[p.second].parentJoint}
        and objects[p.first].parentJoint != objects[p.second].parentJoint
    ]
    assert adjacent
    assert len(candidate_pairs(model, geometry)) == len(geometry.collisionPairs) - len(adjacent)


def test_never_and_always_colliding_pairs_are_dropped() -> None:
    """Pairs that never meet, or always do (a 2 m ball on link1 and link3), are dropped."""
    text = (ROBOTS / "planar4r.urdf").read_text()
    ball = '<collision name="ball"><geometry><sphere radius="2.0"/></geometry></collision>'
    big = text.replace('<link name="link1">', '<link name="link1">' + ball, 1)
    robot = load_urdf_string(big, "tip")
    model, geometry = robot.model, robot.world.collision_model
    objects = geometry.geometryObjects
    kept = set(sampled_pairs(model, geometry))
    cands = candidate_pairs(model, geometry)
    assert kept and kept < set(cands)
    ball_id = next(
        i for i, o in enumerate(objects) if getattr(o.geometry, "radius", 0) == pytest.approx(2.0)
    )
    # link3's shaft and its near cap (at joint 3, at most 1.5 m from the base) are
    # always inside the ball; its far cap (up to 2.25 m out) only sometimes
    link3 = [i for i, o in enumerate(objects) if o.parentJoint == 3]
    always = [(ball_id, j) for j in link3 if not hasattr(objects[j].geometry, "radius")]
    always.append((ball_id, link3[1]))
    assert all(p in cands and p not in kept for p in always)
    assert (ball_id, link3[2]) in kept
    # link1's shaft against link3's shaft: sometimes in collision (arm folded), kept
    shaft1, shaft3 = (
        next(
            i
            for i, o in enumerate(objects)
            if o.parentJoint == j and hasattr(o.geometry, "halfLength")
        )
        for j in (1, 3)
    )
    assert (shaft1, shaft3) in kept


def test_srdf_disable_collisions_removes_pairs(tmp_path: Path) -> None:
    folder = robot_dir(tmp_path)
    computed = load_urdf(folder / "planar4r.urdf", "tip")
    names = {o.name: o for o in computed.world.collision_model.geometryObjects}

    def links(robot: ftp.Robot) -> set[frozenset[int]]:
        return {
            frozenset((int(names[a].parentJoint), int(names[b].parentJoint)))
            for a, b in robot.world.self_collision_pairs
        }

    (folder / "robot.srdf").write_text(SRDF.format(more=""))
    task = ftp.load_task(write_task(folder, 'srdf = "robot.srdf"'))
    robot = task.build_robot()
    assert frozenset((1, 3)) not in links(robot)
    assert frozenset((2, 4)) in links(robot)  # not disabled: kept, though "never" did not run
    assert robot.world.self_pairs_origin == f"from {folder / 'robot.srdf'}"
    code, out, _ = run_captured(["info", folder / "task.toml"])
    assert code == 0
    count = len(robot.world.self_collision_pairs)
    assert f"self-collision: {count} pairs from {folder / 'robot.srdf'}" in out
    # non-vacuity: without the SRDF, link1-link3 pairs are computed and kept
    assert frozenset((1, 3)) in links(computed)
    # everything disabled: no self pairs
    more = "".join(
        f'<disable_collisions link1="{a}" link2="{b}"/>'
        for a, b in (("link1", "link4"), ("link2", "link4"))
    )
    (folder / "robot.srdf").write_text(SRDF.format(more=more))
    assert ftp.load_task(folder / "task.toml").build_robot().world.self_collision_pairs == []


@pytest.mark.parametrize(
    ("content", "where", "needle"),
    [
        ("<robot><disable_collisions link1='link1'/></robot>", "inside", "lacks link1 or link2"),
        ("not xml <", "inside", "not valid XML"),
        (
            '<?xml version="1.0"?><!DOCTYPE r [<!ENTITY a "x">]><robot/>',
            "inside",
            "DOCTYPE",
        ),
        ("<model/>", "inside", "not <robot>"),
        (SRDF.format(more=""), "outside", "outside the robot's folder"),
    ],
)
def test_bad_srdf_is_refused_naming_the_field(
    tmp_path: Path, content: str, where: str, needle: str
) -> None:
    folder = robot_dir(tmp_path)
    if where == "outside":
        other = tmp_path / "elsewhere"
        other.mkdir()
        (other / "robot.srdf").write_text(content)
        extra = 'srdf = "../elsewhere/robot.srdf"'
    else:
        (folder / "robot.srdf").write_text(content)
        extra = 'srdf = "robot.srdf"'
    task = write_task(folder, extra)
    with pytest.raises(TaskFileError) as info:
        ftp.load_task(task).build_robot()
    assert info.value.field == "robot.srdf" and needle in str(info.value)
    code, _, err = run_captured(["info", task])
    lines = stderr_lines(err)
    assert code == 2 and len(lines) == 1 and "robot.srdf" in lines[0], err
    # non-vacuity: a good SRDF in the same place is accepted
    target = (folder / "robot.srdf") if where == "inside" else (tmp_path / "elsewhere/robot.srdf")
    target.write_text(SRDF.format(more=""))
    if where == "outside":  # its folder listed as a package directory
        write_task(folder, extra + '\npackage_dirs = ["../elsewhere"]')
    assert run_captured(["info", task])[0] == 0


def test_missing_srdf_is_refused(tmp_path: Path) -> None:
    folder = robot_dir(tmp_path)
    with pytest.raises(TaskFileError) as info:
        ftp.load_task(write_task(folder, 'srdf = "nope.srdf"'))
    assert info.value.field == "robot.srdf" and "file not found" in str(info.value)


def test_cache_is_reused_and_recomputed_when_the_robot_changes(tmp_path: Path, cache: Path) -> None:
    folder = robot_dir(tmp_path)
    urdf = folder / "planar4r.urdf"
    clock = time.perf_counter()
    first = load_urdf(urdf, "tip")
    first_s = time.perf_counter() - clock
    files = sorted(cache.glob("*.json"))
    assert len(files) == 1
    assert "in " in first.world.self_pairs_origin and str(files[0]) in first.world.self_pairs_origin
    stored = json.loads(files[0].read_text())
    assert sorted(map(tuple, stored["pairs"])) == sorted(first.world.self_collision_pairs)
    # second load: read from the file (its content is what is used)
    stored["pairs"] = stored["pairs"][:2]
    files[0].write_text(json.dumps(stored))
    clock = time.perf_counter()
    second = load_urdf(urdf, "tip")
    second_s = time.perf_counter() - clock
    assert second.world.self_collision_pairs == [tuple(p) for p in stored["pairs"]]
    assert second.world.self_pairs_origin == (
        f"computed from 3000 random postures (cached in {files[0]})"
    )
    assert second_s < first_s + 0.5
    # a corrupt cache file is taken as absent: recomputed and rewritten
    for corrupt in ("{not json", json.dumps({"version": 1, "pairs": [["nope", "link1_0"]]})):
        files[0].write_text(corrupt)
        again = load_urdf(urdf, "tip")
        assert sorted(again.world.self_collision_pairs) == sorted(first.world.self_collision_pairs)
        assert json.loads(files[0].read_text())["pairs"]
    # the robot changes (joint 2's limits): a new cache entry
    urdf.write_text(urdf.read_text().replace("2.6179938779914944", "2.0", 2))
    load_urdf(urdf, "tip")
    assert len(list(cache.glob("*.json"))) == 2


def test_unwritable_cache_is_no_error(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv(CACHE_ENV, str(blocker / "sub"))
    robot = load_urdf(ROBOTS / "planar4r.urdf", "tip")
    assert robot.world.self_collision_pairs
    assert "(not cached)" in robot.world.self_pairs_origin


def test_example_robot_data_pairs_say_so() -> None:
    robot = ftp.load_example_robot("panda", "panda_hand_tcp")
    assert robot.world.self_pairs_origin.startswith("from example-robot-data's SRDF")
    assert isinstance(robot.model, pin.Model)


def test_a_plan_with_an_srdf_verifies_with_the_same_pairs(tmp_path: Path) -> None:
    """``task.json`` records the SRDF: ``ftp verify`` rebuilds the same self pairs."""
    folder = tmp_path / "robot"
    folder.mkdir()
    shutil.copy(ROBOTS / "planar3r.urdf", folder / "planar3r.urdf")
    (folder / "p3.srdf").write_text(
        '<robot name="planar3r"><disable_collisions link1="link1" link2="link3"/></robot>'
    )
    task = folder / "task.toml"
    task.write_text(
        TASK.format(urdf="planar3r.urdf", extra='srdf = "p3.srdf"').replace(
            'kind = "circle"\ncenter = [1.6, 0.0]\nradius = 0.5\n',
            'kind = "polyline"\npoints = [[1.9, -0.3], [1.9, 0.3]]\n',
        )
        + "[planner]\nspacing_deg = 2.0\n"
    )
    out = tmp_path / "out"
    code, _, err = run_captured(["plan", task, "--out", out, "-q", "--no-figures"])
    assert code == 0, err
    assert json.loads((out / "task.json").read_text())["robot"]["srdf"] == str(folder / "p3.srdf")
    from ftp.results import load_saved_plan

    planned_pairs = set(ftp.load_task(task).build_robot().world.self_collision_pairs)
    # the SRDF travels with the plan: reloading reads DIR/robot.srdf, not the original
    assert (out / "robot.srdf").read_bytes() == (folder / "p3.srdf").read_bytes()
    (folder / "p3.srdf").unlink()
    saved = load_saved_plan(out)
    assert saved.problem.robot.world.self_pairs_origin == f"from {out / 'robot.srdf'}"
    assert set(saved.problem.robot.world.self_collision_pairs) == planned_pairs
    assert run_captured(["verify", out, "-q", "--no-figures"])[0] == 0


@pytest.mark.parametrize(("name", "tip"), [("panda", "panda_hand_tcp"), ("xarm7", "link_eef")])
def test_srdf_reading_agrees_with_pinocchios(name: str, tip: str) -> None:
    """The package's SRDF read as data gives the pairs Pinocchio's own SRDF parser leaves."""
    import example_robot_data as erd

    from ftp.model.loaders import read_srdf

    srdf_path = Path(erd.robots_loader.loader(name).srdf_path)
    srdf = read_srdf(srdf_path, [srdf_path.parent])
    assert len(srdf.disabled) > 10
    ours = ftp.load_example_robot(name, tip, srdf)
    theirs = ftp.load_example_robot(name, tip)
    assert ours.world.self_collision_pairs
    assert set(ours.world.self_collision_pairs) == set(theirs.world.self_collision_pairs)
    assert ours.world.self_pairs_origin == f"from {srdf_path}"


UR10_TASK = """\
name = "ur10-axis"
[robot]
model = "ur10"
tip = "tool0"
[task]
space = "axis"
tool_axis = [0, -1, 1]
direction = [0, 0, -1]
duration = 4.0
steps = 12
[path]
kind = "polyline"
points = [[0.6, -0.05, 0.3], [0.6, 0.05, 0.3]]
closed = false
"""


def test_example_arm_without_srdf_gets_computed_pairs(tmp_path: Path, cache: Path) -> None:
    """The UR10 ships without an SRDF: it gets computed pairs (cached), not none.

    Checked against Pinocchio and coal directly: at random postures (other
    than the sampler's), every non-adjacent pair is tested; where a kept pair
    touches, the arm's world reports a collision, and such postures exist, so
    an arm with no pairs (as before) missed real self-collisions.
    """
    robot = load_example_robot("ur10", "tool0")
    world = robot.world
    pairs = world.self_collision_pairs
    assert len(pairs) == 13  # seeded: the figure the README gives (before: none)
    origin = world.self_pairs_origin
    assert origin.startswith("computed from 3000 random postures in ")
    assert str(cache) in origin and "has no SRDF" in origin
    # the SRDF adjacency rule: never two geometries of one link or of adjacent links
    for a, b in joints_of(robot):
        assert a != b and robot.model.parents[a] != b and robot.model.parents[b] != a
    # independent check: every non-adjacent pair, through Pinocchio and coal directly
    model, geometry = robot.model, world.collision_model.copy()
    cands = candidate_pairs(model, geometry)
    geometry.removeAllCollisionPairs()
    for i, j in cands:
        geometry.addCollisionPair(pin.CollisionPair(i, j))
    gdata, data = geometry.createData(), model.createData()
    names = [o.name for o in geometry.geometryObjects]
    kept = set(pairs)
    rng = np.random.default_rng(7)
    hits = 0
    for q in rng.uniform(-np.pi, np.pi, (300, robot.n)):
        pin.computeCollisions(model, data, geometry, gdata, q, False)
        touching = {
            (names[i], names[j])
            for k, (i, j) in enumerate(cands)
            if gdata.collisionResults[k].isCollision()
        }
        if touching & kept:
            hits += 1
            assert world.in_collision(q), q
    assert hits > 0  # real self-collisions, which no pairs at all would miss
    assert len(load_example_robot("ur5", "tool0").world.self_collision_pairs) == 17  # its SRDF
    # a second build reads the cache
    again = load_example_robot("ur10", "tool0").world
    assert again.self_collision_pairs == pairs
    assert again.self_pairs_origin.startswith("computed from 3000 random postures (cached in ")
    # ftp info says how many and where from
    task = tmp_path / "ur10.toml"
    task.write_text(UR10_TASK)
    code, out, err = run_captured(["info", task])
    assert code == 0, err
    line = next(x for x in out.splitlines() if x.startswith("self-collision"))
    assert f"self-collision: {len(pairs)} pairs computed from 3000 random postures" in line


def _urdf_adjacent_links(urdf_path: str) -> set[frozenset[str]]:
    """Parent and child link of every joint of a URDF file, read from its XML."""
    import xml.etree.ElementTree as ET

    root = ET.parse(urdf_path).getroot()
    return {
        frozenset((j.find("parent").get("link"), j.find("child").get("link")))  # type: ignore[union-attr]
        for j in root.findall("joint")  # not the <joint> of a <transmission>
    }


def test_example_srdf_pairs_never_join_adjacent_links() -> None:
    """The Kinova's package SRDF leaves adjacent links paired: ftp drops them, the rest stays."""
    import example_robot_data.robots_loader as loaders

    loader = loaders.ROBOTS["kinova"]()
    adjacent = _urdf_adjacent_links(loader.df_path)
    robot = ftp.load_example_robot("kinova", "j2s6s200_end_effector", space="pose")
    world = robot.world
    objects, frames = world.collision_model.geometryObjects, world.model.frames
    kept = [
        frozenset(
            (frames[objects[p.first].parentFrame].name, frames[objects[p.second].parentFrame].name)
        )
        for p in world.collision_model.collisionPairs[: world._self_pair_count]
    ]
    assert kept and not any(pair in adjacent for pair in kept)
    # non-vacuity: the SRDF alone (Pinocchio's reading of it) keeps adjacent links
    raw = loader.robot.collision_model.copy()
    raw.addAllCollisionPairs()
    pin.removeCollisionPairs(loader.robot.model, raw, loader.srdf_path, False)
    raw_frames = loader.robot.model.frames
    raw_links = [
        frozenset(
            (
                raw_frames[raw.geometryObjects[p.first].parentFrame].name,
                raw_frames[raw.geometryObjects[p.second].parentFrame].name,
            )
        )
        for p in raw.collisionPairs
    ]
    assert any(pair in adjacent for pair in raw_links)
    # and the pairs of non-adjacent links the SRDF keeps are all still there
    assert {p for p in raw_links if p not in adjacent} <= set(kept)
