"""A meshcat 3-D view of a task: the arm, the obstacles, the path, planning and playback.

The viewer starts its own meshcat server, bound to 127.0.0.1 only (ZeroMQ and
web side: see :mod:`ftp.viz.meshcat_server`), which exits when this process
does, by any signal, or uses a ``meshcat.Visualizer`` you pass. It needs no browser and no display:
:meth:`Viewer.save_html` writes a self-contained page (meshcat's JavaScript
inlined, no CDN) of the scene and its animation. In Jupyter,
:meth:`Viewer.jupyter_cell` shows the live scene inline.

The robot's visual geometry (from its URDF or xacro) is loaded through
Pinocchio's ``MeshcatVisualizer``, its meshes as compact binary buffers
(:mod:`ftp.viz.meshes`: read once, decimated, the file's colours kept) and
without Pinocchio's hidden second copy for the collision group. Animations are
meshcat keyframes of every visual geometry's placement (poses, the geometry
sent once), so they play in the saved page too; a UR10's page with its ghost
arm is under 2 MB (25 MB and 49 MB before, as the README measures).
"""

from __future__ import annotations

import contextlib
import html
import io
import weakref
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import coal
import meshcat
import meshcat.geometry as mg
import numpy as np
import pinocchio as pin
from meshcat.animation import Animation
from pinocchio.visualize import MeshcatVisualizer

from ..exceptions import FtpError
from ..execution.control import JointReference, resolve_joint
from ..execution.recovery import Recovery
from ..io import write_file
from ..model.robot import Robot
from ..path import CartesianPath
from ..planner.problem import PlanningProblem
from ..planner.sweep import StepSets
from .meshcat_server import start_server
from .meshes import CompactMeshGeometry, load_compact_mesh

__all__ = ["Viewer", "CompactMeshcatVisualizer", "STATUS_COLORS"]

#: Colours of preimage postures by membership: acceptable, tolerant to some
#: failures only, in S but tolerant to none, outside S.
STATUS_COLORS = {
    "acceptable": (0.10, 0.70, 0.20),
    "some": (1.00, 0.65, 0.00),
    "none": (0.55, 0.55, 0.55),
    "outside": (0.85, 0.10, 0.10),
}


def _hex_color(rgba: Sequence[float]) -> int:
    """An RGB(A) colour in [0, 1] as three.js's integer 0xRRGGBB."""
    red, green, blue = (int(float(c) * 255) for c in rgba[:3])
    return red * 256**2 + green * 256 + blue


class CompactMeshcatVisualizer(MeshcatVisualizer):
    """Pinocchio's meshcat visualizer with meshes sent as :class:`CompactMeshGeometry`.

    Primitives (boxes, cylinders, spheres...) are drawn by Pinocchio as before;
    a geometry with a mesh file is sent once, decimated, as binary buffers. As
    in Pinocchio's viewer, a COLLADA file keeps its own material colours unless
    the URDF overrides them, any other file takes the URDF colour, and a
    ``color`` given (the ghost's) replaces both.
    """

    def loadViewerGeometryObject(
        self, geometry_object: pin.GeometryObject, geometry_type: Any, color: Any = None
    ) -> None:
        """Draw one geometry object (a mesh compactly, anything else as Pinocchio does)."""
        path = geometry_object.meshPath
        if isinstance(geometry_object.geometry, coal.ShapeBase) or not (
            path and Path(path).is_file()
        ):
            super().loadViewerGeometryObject(geometry_object, geometry_type, color)
            return
        file_colors = (
            color is None
            and Path(path).suffix.lower() == ".dae"
            and not geometry_object.overrideMaterial
        )
        rgba = geometry_object.meshColor if color is None else color
        mesh = load_compact_mesh(path, file_colors=file_colors)
        material = mg.MeshPhongMaterial(
            color=0xFFFFFF if file_colors else _hex_color(rgba), vertexColors=file_colors
        )
        if float(rgba[3]) != 1.0 and not file_colors:
            material.transparent = True
            material.opacity = float(rgba[3])
        node = self.viewer[self.getViewerNodeName(geometry_object, geometry_type)]
        node.set_object(CompactMeshGeometry(mesh, colors=file_colors), material)


#: Where and how a viewer's caption sits over the saved page.
_CAPTION_STYLE = (
    "position: fixed; top: 8px; left: 8px; z-index: 10; padding: 4px 8px; "
    "font: 14px sans-serif; color: #222; background: rgba(255, 255, 255, 0.85); "
    "border-radius: 4px; pointer-events: none"
)


def _stop_server(proc: Any) -> None:
    """Kill a meshcat server process (``Visualizer.close`` is broken in 0.3.2)."""
    if proc is not None and proc.poll() is None:
        proc.kill()
        proc.wait(timeout=10)


class Viewer:
    """A meshcat scene of one robot and task.

    Args:
        robot: The arm (its visual geometry and obstacles are drawn).
        path: The Cartesian path, drawn as a line (optional).
        visualizer: A meshcat visualizer to draw into; by default a new
            server is started on 127.0.0.1.

    Example::

        viewer = Viewer.from_task(task)
        plan = ftp.plan(task, viewer=viewer)     # streams the swept sets
        viewer.play(plan.times, plan.trajectory)
        viewer.save_html("scene.html")
        viewer.close()
    """

    def __init__(
        self,
        robot: Robot,
        path: CartesianPath | None = None,
        visualizer: meshcat.Visualizer | None = None,
    ) -> None:
        self.robot = robot
        self.path = path
        self._owns_server = visualizer is None
        proc = None
        if visualizer is None:
            proc, zmq_url = start_server()  # web side on 127.0.0.1 too, unlike meshcat's own
            with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints its URL
                visualizer = meshcat.Visualizer(zmq_url=zmq_url)
        self.vis = visualizer
        self.server_process = proc
        # the server dies with this object even if close() is never reached
        self._finalizer = weakref.finalize(self, _stop_server, proc)
        self._data = robot.model.createData()
        self._robots: dict[str, CompactMeshcatVisualizer] = {}
        self.caption: str | None = None
        self._load_robot("robot")
        self.show_scene()

    @classmethod
    def from_problem(
        cls, problem: PlanningProblem, visualizer: meshcat.Visualizer | None = None
    ) -> Viewer:
        """A viewer of a problem's robot, obstacles and path (nothing is loaded again)."""
        return cls(problem.robot, problem.path, visualizer)

    # -- scene ----------------------------------------------------------------

    def _load_robot(
        self, name: str, color: Sequence[float] | None = None
    ) -> CompactMeshcatVisualizer:
        # no collision model: Pinocchio would send every mesh a second time, hidden
        viz = CompactMeshcatVisualizer(self.robot.model, None, self.robot.visual_model)
        viz.initViewer(viewer=self.vis)
        viz.loadViewerModel(rootNodeName=name, visual_color=None if color is None else list(color))
        self._robots[name] = viz
        return viz

    def url(self) -> str:
        """Address of the live scene (served on 127.0.0.1)."""
        return str(self.vis.url())

    def show_scene(self) -> None:
        """Draw the obstacles and the path, and the arm at its neutral posture."""
        for index, obstacle in enumerate(self.robot.world.obstacles):
            geometry, pose = obstacle.meshcat_geometry()
            node = self.vis["obstacles"][f"{index}_{obstacle.name}"]
            node.set_object(geometry, mg.MeshLambertMaterial(color=0x8899AA, opacity=0.6))
            node.set_transform(pose)
        if self.path is not None:
            points = self._world_points(self.path.position(np.linspace(0, self.path.duration, 400)))
            self.vis["path"].set_object(
                mg.Line(mg.PointsGeometry(points.T), mg.LineBasicMaterial(color=0x1F4FD8))
            )
        self.display(pin.neutral(self.robot.model))

    def _world_points(self, points: np.ndarray) -> np.ndarray:
        points = np.atleast_2d(points)
        out = np.zeros((len(points), 3))
        out[:, : min(points.shape[1], 3)] = points[:, :3]
        return out

    def display(self, q: np.ndarray, name: str = "robot") -> None:
        """Show the arm at posture ``q`` [rad]."""
        self._robots[name].display(np.asarray(q, dtype=float))

    # -- planning -------------------------------------------------------------

    def joint_positions_world(self, q_batch: np.ndarray) -> np.ndarray:
        """World positions (N, n, 3) of every joint's origin for a batch of postures."""
        q_batch = np.atleast_2d(q_batch)
        out = np.empty((len(q_batch), self.robot.n, 3))
        for i, q in enumerate(q_batch):
            pin.forwardKinematics(self.robot.model, self._data, q)
            out[i] = [self._data.oMi[j].translation for j in range(1, self.robot.model.njoints)]
        return out

    @staticmethod
    def status_colors(sets: StepSets) -> np.ndarray:
        """RGB (N, 3) of each preimage sample by membership (:data:`STATUS_COLORS`)."""
        status = sets.status()
        palette = np.array([STATUS_COLORS[k] for k in ("acceptable", "some", "none", "outside")])
        return np.asarray(palette[status])

    def show_step(self, k: int, sets: StepSets) -> None:
        """Draw the preimage samples of step ``k`` coloured by membership.

        Each posture is drawn as the positions of its joints (the elbows and
        wrists of the self-motion), so the coloured curves show where along
        the self-motion the arm may be.
        """
        joints = self.joint_positions_world(sets.preimage.postures)
        colors = np.repeat(self.status_colors(sets), joints.shape[1], axis=0)
        points = joints.reshape(-1, 3)
        self.vis["planning"]["preimage"].set_object(
            mg.PointsGeometry(points.T, color=colors.T), mg.PointsMaterial(size=0.012)
        )
        self.display(sets.preimage.postures[int(np.argmax(sets.acceptable))])

    def show_plan(self, plan: Any) -> None:
        """Draw the chosen trajectory's joint paths and animate it (if there is one)."""
        if plan.trajectory is None:
            return
        joints = self.joint_positions_world(plan.trajectory)
        for j in range(joints.shape[1]):
            self.vis["planning"]["trajectory"][self.robot.joint_names[j]].set_object(
                mg.Line(mg.PointsGeometry(joints[:, j].T), mg.LineBasicMaterial(color=0x119933))
            )
        self.play(plan.times, plan.trajectory)

    # -- playback -------------------------------------------------------------

    def play(
        self,
        times: np.ndarray,
        postures: np.ndarray,
        locked_joint: int | str | None = None,
        failure_time: float | None = None,
        ghost: np.ndarray | None = None,
        fps: int = 30,
    ) -> None:
        """Animate a joint trajectory (keyframes, kept in the saved HTML).

        Args:
            times: Sample times (K,) [s].
            postures: Postures (K, n) [rad].
            locked_joint: A joint that fails at ``failure_time``, by index
                from 0 or URDF name; a red marker sits on it from then on.
            failure_time: When it fails [s].
            ghost: Postures (K, n) of a translucent second arm (the planned
                trajectory, to compare with the executed one).
            fps: Animation frame rate.

        Raises:
            FtpError: If the shapes disagree or the joint is unknown.
        """
        if locked_joint is not None:
            locked_joint = resolve_joint(locked_joint, self.robot.joint_names)
        times = np.asarray(times, dtype=float)
        postures = np.asarray(postures, dtype=float)
        if postures.shape != (len(times), self.robot.n):
            raise FtpError(f"postures must be ({len(times)}, {self.robot.n}), got {postures.shape}")
        frames = np.arange(0.0, times[-1] + 1e-9, 1.0 / fps)
        sample = [JointReference(times, postures).at(frames)]
        names = ["robot"]
        if ghost is not None:
            if "ghost" not in self._robots:
                self._load_robot("ghost", color=(0.2, 0.4, 1.0, 0.3))
            sample.append(JointReference(times, ghost).at(frames))
            names.append("ghost")
        marker = self.vis["failure"]
        if locked_joint is not None:
            marker.set_object(mg.Sphere(0.04), mg.MeshLambertMaterial(color=0xDD2222))
        animation = Animation(default_framerate=fps)
        for i, t in enumerate(frames):
            with animation.at_frame(self.vis, i) as frame:
                for name, qs in zip(names, sample):
                    self._keyframe(frame, name, qs[i])
                if locked_joint is not None:
                    failed = failure_time is not None and t >= failure_time
                    position = self.joint_positions_world(sample[0][i])[0, locked_joint]
                    frame["failure"].set_transform(pin.SE3(np.eye(3), position).homogeneous)
                    frame["failure"].set_property("visible", "boolean", bool(failed))
        self.vis.set_animation(animation, play=True, repetitions=1)

    def play_recovery(
        self, recovery: Recovery, planned: JointReference | None = None, fps: int = 30
    ) -> None:
        """Animate a recovery run (:meth:`ftp.Plan.recovery`), the plan as a ghost.

        The arm follows ``recovery.postures``; a red marker sits on the locked
        joint (:attr:`Recovery.joint`) from :attr:`Recovery.failure_time` on;
        ``planned`` (the planned trajectory), when given, is the translucent
        ghost at the run's instants. :attr:`caption` becomes the run's
        :attr:`Recovery.outcome` (who locks when; completes, or the first
        event), shown over the saved page.

        Args:
            recovery: The run.
            planned: The planned trajectory, as the executor follows it.
            fps: Animation frame rate.
        """
        ghost = None if planned is None else planned.at(recovery.times)
        self.play(
            recovery.times,
            recovery.postures,
            recovery.joint_index,
            recovery.failure_time,
            ghost=ghost,
            fps=fps,
        )
        self.caption = recovery.outcome

    def _keyframe(self, frame: Any, name: str, q: np.ndarray) -> None:
        viz = self._robots[name]
        pin.forwardKinematics(viz.model, viz.data, q)
        pin.updateGeometryPlacements(viz.model, viz.data, viz.visual_model, viz.visual_data)
        for gid, geom in enumerate(viz.visual_model.geometryObjects):
            transform = viz.visual_data.oMg[gid].homogeneous.copy()
            transform[:3, :3] = transform[:3, :3] @ np.diag(geom.meshScale)
            frame[viz.getViewerNodeName(geom, pin.GeometryType.VISUAL)].set_transform(transform)

    # -- output ---------------------------------------------------------------

    def static_html(self) -> str:
        """The scene and its animation as one self-contained HTML page.

        With a :attr:`caption` (:meth:`play_recovery` sets one), the page
        shows it in its top left corner, over the scene.
        """
        page = str(self.vis.static_html())
        if self.caption is None:
            return page
        caption = (
            f'<div id="ftp-caption" style="{_CAPTION_STYLE}">{html.escape(self.caption)}</div>'
        )
        head, body, rest = page.partition("<body>")
        return head + body + caption + rest if body else caption + page

    def save_html(self, path: str | Path) -> Path:
        """Write :meth:`static_html` to ``path`` atomically; returns the path."""
        return write_file(path, self.static_html().encode())

    def jupyter_cell(self, height: int = 400) -> Any:
        """The live scene, for the last line of a Jupyter cell."""
        return self.vis.jupyter_cell(height=height)

    def render_static(self, height: int = 400) -> Any:
        """A static snapshot of the scene for a Jupyter cell (works without the server)."""
        return self.vis.render_static(height=height)

    def close(self) -> None:
        """Stop the meshcat server this viewer started (``Visualizer.close`` is broken)."""
        if self._owns_server:
            self._finalizer()
        self._owns_server = False

    def __enter__(self) -> Viewer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
