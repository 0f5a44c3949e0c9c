"""The meshcat viewer: what the server holds, the saved page, and a headless render."""

from __future__ import annotations

import base64
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import matplotlib.image as mpimg
import numpy as np
import pinocchio as pin
import pytest
import umsgpack
from conftest import ROOT, SHIPPED, TASKS

import ftp
from ftp.cli import main
from ftp.execution.control import JointReference
from ftp.planner.sweep import StepSets
from ftp.viz.meshes import MAX_FACES, load_compact_mesh
from ftp.viz.viewer import STATUS_COLORS, Viewer

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--window-size=640,480",
]


def scene_commands(html: str) -> list[dict[str, Any]]:
    """The meshcat commands a saved page replays (base64 msgpack blobs)."""
    blobs = re.findall(r'fetch\("data:application/octet-binary;base64,([^"]+)"\)', html)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


@pytest.fixture(scope="module")
def planar_viewer(planar_plan: ftp.Plan) -> Any:
    viewer = Viewer.from_problem(planar_plan.problem)
    viewer.play(planar_plan.times, planar_plan.trajectory, locked_joint=1, failure_time=4.0)
    yield viewer
    viewer.close()


def test_server_binds_to_loopback_and_holds_the_scene(planar_viewer: Viewer) -> None:
    assert planar_viewer.url().startswith("http://127.0.0.1:")
    commands = scene_commands(planar_viewer.static_html())
    objects = {c["path"] for c in commands if c["type"] == "set_object"}
    for geom in planar_viewer.robot.visual_model.geometryObjects:
        assert f"/meshcat/robot/visuals/{geom.name}" in objects
    assert "/meshcat/obstacles/0_cylinder_0" in objects
    assert "/meshcat/path" in objects
    assert "/meshcat/failure" in objects


def test_animation_has_one_keyframe_per_frame_for_every_link(
    planar_viewer: Viewer, planar_plan: ftp.Plan
) -> None:
    commands = scene_commands(planar_viewer.static_html())
    (animation,) = [c for c in commands if c["type"] == "set_animation"]
    frames = int(np.floor(planar_plan.times[-1] * 30 + 1e-9)) + 1
    paths = {a["path"] for a in animation["animations"]}
    for geom in planar_viewer.robot.visual_model.geometryObjects:
        assert f"/meshcat/robot/visuals/{geom.name}" in paths
    for entry in animation["animations"]:
        for track in entry["clip"]["tracks"]:
            assert [k["time"] for k in track["keys"]] == list(range(frames))


def test_keyframes_place_the_links_where_forward_kinematics_does(
    planar_viewer: Viewer, planar_plan: ftp.Plan
) -> None:
    commands = scene_commands(planar_viewer.static_html())
    (animation,) = [c for c in commands if c["type"] == "set_animation"]
    geom = planar_viewer.robot.visual_model.geometryObjects[-1]
    (entry,) = [
        a for a in animation["animations"] if a["path"] == f"/meshcat/robot/visuals/{geom.name}"
    ]
    (position,) = [t for t in entry["clip"]["tracks"] if t["name"] == ".position"]
    frame = 45  # t = 1.5 s
    q = np.array([np.interp(1.5, planar_plan.times, x) for x in planar_plan.trajectory.T])
    robot = planar_viewer.robot
    data = robot.model.createData()
    gdata = robot.visual_model.createData()
    pin.forwardKinematics(robot.model, data, q)
    pin.updateGeometryPlacements(robot.model, data, robot.visual_model, gdata)
    expected = gdata.oMg[len(robot.visual_model.geometryObjects) - 1].translation
    got = np.asarray(position["keys"][frame]["value"])
    assert np.allclose(got, expected, atol=1e-6)


def test_status_colours_follow_membership() -> None:
    sets = StepSets(
        preimage=None,  # not used for the colours
        in_s=np.array([[1, 1, 1, 0], [1, 1, 1, 0]], dtype=bool),
        tolerance=np.array([[1.0, 1.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]]),
    )
    colors = Viewer.status_colors(sets)
    assert np.allclose(colors[0], STATUS_COLORS["acceptable"])
    assert np.allclose(colors[1], STATUS_COLORS["some"])
    assert np.allclose(colors[2], STATUS_COLORS["none"])
    assert np.allclose(colors[3], STATUS_COLORS["outside"])


def _listening_addresses(port: int) -> set[str]:
    """Local addresses (hex, as in /proc/net/tcp*) of sockets listening on ``port``."""
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            local, state = line.split()[1], line.split()[3]
            address, hex_port = local.split(":")
            if state == "0A" and int(hex_port, 16) == port:  # 0A: LISTEN
                found.add(address)
    return found


@pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="needs Linux /proc/net/tcp")
def test_web_server_listens_on_loopback_only(planar_viewer: Viewer) -> None:
    port = int(planar_viewer.url().split(":")[2].split("/")[0])
    assert _listening_addresses(port) == {"0100007F"}  # 127.0.0.1, and nothing else


def test_close_stops_the_server(planar_problem: ftp.PlanningProblem) -> None:
    viewer = Viewer.from_problem(planar_problem)
    proc = viewer.server_process
    assert proc is not None and proc.poll() is None
    viewer.close()
    assert proc.poll() is not None


def test_plan_streams_every_swept_step_to_the_viewer(planar_task: ftp.Task) -> None:
    seen: list[int] = []

    class Recorder:
        def show_step(self, k: int, sets: StepSets) -> None:
            seen.append(k)

        def show_plan(self, plan: ftp.Plan) -> None:
            seen.append(-1)

    task = planar_task
    from dataclasses import replace

    ftp.plan(replace(task, steps=40), task.settings.updated(spacing_deg=1.0), viewer=Recorder())
    assert seen == [*range(39, -1, -1), -1]


def _tip_track(commands: list[dict[str, Any]], arm: str, geom: str) -> np.ndarray:
    """The keyframed positions (frames, 3) of one visual geometry of ``arm`` in a saved page."""
    (animation,) = [c for c in commands if c["type"] == "set_animation"]
    (entry,) = [a for a in animation["animations"] if a["path"] == f"/meshcat/{arm}/visuals/{geom}"]
    (track,) = [t for t in entry["clip"]["tracks"] if t["name"] == ".position"]
    return np.array([k["value"] for k in track["keys"]])


def test_cli_view_writes_html(
    tmp_path: Path, planar_plan: ftp.Plan, capsys: pytest.CaptureFixture[str]
) -> None:
    from ftp.results import load_saved_plan, save_plan

    save_plan(planar_plan, tmp_path / "plan", figures=False)
    html = tmp_path / "scene.html"
    assert main(["view", str(tmp_path / "plan"), "--html", str(html), "--fail", "2@4.0"]) == 0
    page = html.read_text()
    commands = scene_commands(page)
    objects = {c["path"] for c in commands if c["type"] == "set_object"}
    assert any(p.startswith("/meshcat/ghost/visuals/") for p in objects)
    # the arm plays saved.recovery (ftp verify's run), the ghost the plan
    recovery = load_saved_plan(tmp_path / "plan").recovery("joint2", 4.0)
    assert recovery.completes
    out = capsys.readouterr().out
    assert f"{planar_plan.task.name}: {recovery.outcome}" in out.splitlines()
    assert "joint2 locks at t = 4 s: completes" in page.split("</div>")[0]  # the caption
    robot = planar_plan.problem.robot
    geom = robot.visual_model.geometryObjects[-1]
    frames = np.arange(len(_tip_track(commands, "robot", geom.name))) / 30.0

    def placements(times: np.ndarray, postures: np.ndarray) -> np.ndarray:
        data, gdata = robot.model.createData(), robot.visual_model.createData()
        out = []
        for t in frames:
            q = np.array([np.interp(t, times, x) for x in postures.T])
            pin.forwardKinematics(robot.model, data, q)
            pin.updateGeometryPlacements(robot.model, data, robot.visual_model, gdata)
            out.append(gdata.oMg[len(robot.visual_model.geometryObjects) - 1].translation.copy())
        return np.array(out)

    executed = placements(recovery.times, recovery.postures)
    # the ghost: the plan as the executor follows it, at the run's instants
    reference = JointReference(planar_plan.times, planar_plan.trajectory)
    planned = placements(recovery.times, reference.at(recovery.times))
    assert np.allclose(_tip_track(commands, "robot", geom.name), executed, atol=1e-6)
    assert np.allclose(_tip_track(commands, "ghost", geom.name), planned, atol=1e-6)
    # non-vacuity: after the lock the run leaves the plan (the last link by centimetres)
    assert np.abs(executed - planned).max() > 1e-2
    # readable as every other output is (0644 under the usual umask), not 0600
    mask = os.umask(0o022)
    os.umask(mask)
    assert html.stat().st_mode & 0o777 == 0o666 & ~mask
    assert (tmp_path / "plan" / "task.json").stat().st_mode & 0o777 == 0o666 & ~mask
    assert main(["view", str(tmp_path / "plan"), "--html", str(html), "--fail", "7@4.0"]) == 2
    assert main(["view", str(tmp_path / "nothing"), "--html", str(html)]) == 2


#: The most a saved page of a shipped arm may weigh (issue 27: a UR10's was 25 MB).
PAGE_LIMIT_BYTES = 5_000_000


def _dae_diffuse_rgb(path: str) -> set[tuple[int, int, int]]:
    """The diffuse colours of a COLLADA file's materials, read from its XML (0-255)."""
    import xml.etree.ElementTree as ET

    found = set()
    for element in ET.parse(path).iter():
        if element.tag.endswith("color") and element.get("sid") == "diffuse":
            rgb = [float(x) for x in (element.text or "").split()[:3]]
            found.add(tuple(round(c * 255) for c in rgb))
    return found


@pytest.fixture(scope="module")
def ur5_problem() -> ftp.PlanningProblem:
    return ftp.PlanningProblem.from_task(ftp.load_task(TASKS / "ur5_axis.toml"))


def test_compact_mesh_keeps_the_links_shape_and_colours(ur5_problem: ftp.PlanningProblem) -> None:
    geoms = ur5_problem.robot.visual_model.geometryObjects
    (shoulder,) = [g for g in geoms if g.name.startswith("shoulder_link")]
    mesh = load_compact_mesh(shoulder.meshPath)
    # decimated toward the budget (13 492 -> 4 094: the decimator keeps open edges)
    assert mesh.source_faces > 4 * MAX_FACES and len(mesh.faces) < mesh.source_faces / 3
    assert mesh.faces.max() < len(mesh.vertices)
    # the shape: the box of the triangles coal loaded for the same link, within 2 mm
    coal_vertices = shoulder.geometry.vertices()
    assert np.allclose(mesh.vertices.min(axis=0), coal_vertices.min(axis=0), atol=2e-3)
    assert np.allclose(mesh.vertices.max(axis=0), coal_vertices.max(axis=0), atol=2e-3)
    # the colours: the file's materials (the UR blue cap among them), per vertex
    assert mesh.colors is not None
    colors = {tuple(int(c) for c in rgb) for rgb in np.unique(mesh.colors, axis=0)}
    expected = _dae_diffuse_rgb(shoulder.meshPath)
    assert len(expected) >= 2 and colors == expected


def _stand_in_motion(problem: ftp.PlanningProblem) -> tuple[np.ndarray, np.ndarray]:
    """The task's step times and a motion from the neutral posture through every joint."""
    times = problem.times
    s = (times / times[-1])[:, None]
    return times, pin.neutral(problem.robot.model) + s * np.linspace(0.3, 0.9, problem.robot.n)


@pytest.fixture(scope="module")
def ur5_page(ur5_problem: ftp.PlanningProblem, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The page ``ftp view DIR --html FILE --fail 2@2.0`` saves for the UR5 (ghost, marker)."""
    times, postures = _stand_in_motion(ur5_problem)
    page = tmp_path_factory.mktemp("ur5") / "ur5.html"
    with Viewer.from_problem(ur5_problem) as viewer:
        viewer.play(times, postures, 1, 2.0, ghost=postures[::-1].copy())
        viewer.save_html(page)
    return page


def test_saved_page_of_a_shipped_arm_is_small_and_animates(
    ur5_page: Path, ur5_problem: ftp.PlanningProblem
) -> None:
    robot = ur5_problem.robot
    assert ur5_page.stat().st_size < PAGE_LIMIT_BYTES
    commands = scene_commands(ur5_page.read_text())
    meshes = {
        c["path"]: c["object"]
        for c in commands
        if c["type"] == "set_object" and "/visuals/" in c["path"]
    }
    for arm in ("robot", "ghost"):
        for geom in robot.visual_model.geometryObjects:
            sent = meshes.pop(f"/meshcat/{arm}/visuals/{geom.name}")  # each mesh sent once
            (geometry,) = sent["geometries"]
            assert geometry["type"] == "BufferGeometry"
            assert len(geometry["data"]["attributes"]["position"]["array"].data) > 1000
    assert not meshes  # and nothing else: no hidden collision copy
    (animation,) = [c for c in commands if c["type"] == "set_animation"]
    frames = int(np.floor(ur5_problem.times[-1] * 30 + 1e-9)) + 1
    tracks = {
        (a["path"], t["name"]): t for a in animation["animations"] for t in a["clip"]["tracks"]
    }
    for arm in ("robot", "ghost"):
        for geom in robot.visual_model.geometryObjects:
            for name in (".position", ".quaternion"):
                keys = tracks[(f"/meshcat/{arm}/visuals/{geom.name}", name)]["keys"]
                assert [k["time"] for k in keys] == list(range(frames))
    # the animation is poses only (no geometry per frame), and the robot's are the plan's
    assert {name for _, name in tracks} <= {".position", ".quaternion", ".scale", ".visible"}
    times, postures = _stand_in_motion(ur5_problem)
    frame = 45  # t = 1.5 s
    q = np.array([np.interp(frame / 30, times, x) for x in postures.T])
    data, gdata = robot.model.createData(), robot.visual_model.createData()
    pin.forwardKinematics(robot.model, data, q)
    pin.updateGeometryPlacements(robot.model, data, robot.visual_model, gdata)
    for gid, geom in enumerate(robot.visual_model.geometryObjects):
        position = tracks[(f"/meshcat/robot/visuals/{geom.name}", ".position")]["keys"][frame]
        assert np.allclose(position["value"], gdata.oMg[gid].translation, atol=1e-6)


def test_pinocchios_own_meshes_would_make_the_page_too_large(
    ur5_problem: ftp.PlanningProblem,
) -> None:
    """Non-vacuity of the size limit: the same arm sent as Pinocchio sends it exceeds it."""
    from pinocchio.visualize import MeshcatVisualizer

    robot = ur5_problem.robot
    with Viewer.from_problem(ur5_problem) as viewer:
        viz = MeshcatVisualizer(robot.model, robot.visual_model, robot.visual_model)
        viz.initViewer(viewer=viewer.vis)
        viz.loadViewerModel(rootNodeName="pinocchio")
        assert len(viewer.static_html().encode()) > PAGE_LIMIT_BYTES


def _screenshot(page: Path, out: Path, tmp_path: Path) -> np.ndarray:
    subprocess.run(
        [
            str(CHROMIUM),
            *CHROMIUM_FLAGS,
            f"--user-data-dir={tmp_path / ('profile-' + out.stem)}",
            "--virtual-time-budget=3000",
            f"--screenshot={out}",
            page.as_uri(),
        ],
        check=True,
        capture_output=True,
        timeout=120,
    )
    return np.asarray(mpimg.imread(out))[..., :3]


@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (make test installs it)")
def test_saved_page_renders_the_arm_in_headless_chromium(
    tmp_path: Path, planar_task: ftp.Task, planar_plan: ftp.Plan
) -> None:
    import meshcat

    from ftp.results import save_plan

    # the page the issue names: ftp view DIR --html FILE --fail 2@4.0
    save_plan(planar_plan, tmp_path / "plan", figures=False)
    page = tmp_path / "planar3r.html"
    assert main(["view", str(tmp_path / "plan"), "--html", str(page), "--fail", "2@4.0"]) == 0
    empty_vis = meshcat.Visualizer()
    try:
        empty = tmp_path / "empty.html"
        empty.write_text(empty_vis.static_html())
    finally:
        empty_vis.window.server_proc.kill()
    scene = _screenshot(page, tmp_path / "scene.png", tmp_path)
    blank = _screenshot(empty, tmp_path / "empty.png", tmp_path)
    assert scene.shape == blank.shape and scene.std() > 0.05  # not a blank page
    differs = np.abs(scene - blank).sum(axis=2) > 0.1
    assert differs.sum() > 500  # the arm, the obstacle and the path are drawn


VIEWER_PARENT = """
import sys, threading, time
import ftp
from ftp.viz.viewer import Viewer

problem = ftp.PlanningProblem.from_task(ftp.load_task(sys.argv[1]))
viewers = []
def open_viewer():
    viewers.append(Viewer.from_problem(problem))
if sys.argv[2] == "thread":  # the watchdog alone: no parent-death signal from a thread
    worker = threading.Thread(target=open_viewer)
    worker.start()
    worker.join()
else:
    open_viewer()
viewer = viewers[0]
print(viewer.server_process.pid, viewer.url(), viewer.vis.window.zmq_url, flush=True)
time.sleep(600)
"""


def _alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie holds no sockets: not alive)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except (FileNotFoundError, ProcessLookupError):
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


@pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="needs Linux /proc")
@pytest.mark.parametrize(
    ("how", "where"),
    [(signal.SIGKILL, "main"), (signal.SIGTERM, "main"), (signal.SIGKILL, "thread")],
)
def test_the_server_dies_with_the_process_that_started_it(how: int, where: str) -> None:
    parent = subprocess.Popen(
        [sys.executable, "-c", VIEWER_PARENT, str(SHIPPED), where],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert parent.stdout is not None
        pid_text, url, zmq_url = parent.stdout.readline().split()
        server = int(pid_text)
        ports = [int(url.split(":")[2].split("/")[0]), int(zmq_url.rsplit(":", 1)[1])]
        # non-vacuity: while its parent lives, the server runs and listens
        time.sleep(1.0)
        assert _alive(server)
        assert all(_listening_addresses(port) == {"0100007F"} for port in ports)
        parent.send_signal(how)
        parent.wait(timeout=10)
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline and (
            _alive(server) or any(_listening_addresses(port) for port in ports)
        ):
            time.sleep(0.1)
        assert not _alive(server)
        assert not any(_listening_addresses(port) for port in ports)
    finally:
        parent.kill()
        parent.wait(timeout=10)


@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (make test installs it)")
def test_saved_page_of_a_shipped_arm_renders_in_headless_chromium(
    ur5_page: Path, tmp_path: Path
) -> None:
    import meshcat

    empty_vis = meshcat.Visualizer()
    try:
        empty = tmp_path / "empty.html"
        empty.write_text(empty_vis.static_html())
    finally:
        empty_vis.window.server_proc.kill()
    scene = _screenshot(ur5_page, tmp_path / "ur5.png", tmp_path)
    blank = _screenshot(empty, tmp_path / "empty.png", tmp_path)
    differs = np.abs(scene - blank).sum(axis=2) > 0.1
    assert differs.sum() > 500  # the arm (its meshes decoded), the obstacles and the path
