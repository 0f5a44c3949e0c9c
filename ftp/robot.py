"""The robot: one object around a Pinocchio model, its data and coal geometry.

:class:`Robot` is the only place that touches Pinocchio and coal. It loads an
arm from a URDF file or string, a xacro file (expanded by xacrodoc) or an
example-robot-data name; knows the tip frame, the joint limits and the task
space; and answers, for one posture or a batch ``Q`` of shape ``(N, n)``: tip
pose, task Jacobian, joint-limit and collision status against the obstacles.
Derived state (limits overrides, obstacle pairs, geometry pools) lives on this
object, never on ``pin.Model``.

Collision pairs are of two kinds. *Self pairs* (link against link of the arm)
come with the collision model: an example-robot-data arm gets every pair of
geometries on different joints minus the pairs its SRDF disables (adjacent
links, pairs that never touch); a URDF or xacro arm has none. *Obstacle pairs*
(every robot geometry against every obstacle) are added here. The security
margin ``clearance`` applies to obstacle pairs only; self pairs use margin 0.
"""

from __future__ import annotations

import contextlib
import functools
import os
import sys
import tempfile
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin

from .exceptions import FrameNotFound, RobotError, ShapeError
from .kinematics import SerialChain
from .obstacles import Obstacle
from .task_space import TASK_SPACES, TaskSpace

__all__ = ["Robot", "example_robot_names", "expand_xacro", "load_example_robot"]


class _NativeStderr:
    text = ""


@contextlib.contextmanager
def _captured_stderr() -> Iterator[_NativeStderr]:
    """Capture what C++ code (urdfdom) writes to file descriptor 2.

    The URDF parser prints its own errors straight to the process's standard
    error; they are captured here and folded into the one-line FtpError.
    """
    captured = _NativeStderr()
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as sink:
        os.dup2(sink.fileno(), 2)
        try:
            yield captured
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            captured.text = sink.read().decode(errors="replace")


def _check_batch(name: str, q_batch: np.ndarray, n: int) -> np.ndarray:
    q_batch = np.asarray(q_batch, dtype=float)
    if q_batch.ndim == 1:
        q_batch = q_batch[None, :]
    if q_batch.ndim != 2 or q_batch.shape[1] != n:
        raise ShapeError(name, f"(N, {n})", q_batch.shape)
    return q_batch


class Robot:
    """A serial arm of revolute joints with a tip frame and a task space.

    Args:
        model: Pinocchio kinematic model (revolute joints only).
        collision_model: Its collision geometry (coal through Pinocchio).
        tip: Name of the tip frame.
        space: Task space name, one of ``"xy"``, ``"xyz"``, ``"pose"``.
        rotation_tool_world: Tool orientation for ``space = "pose"``.
        lower: Lower joint limits [rad]; the model's when ``None``.
        upper: Upper joint limits [rad]; the model's when ``None``.
        obstacles: Obstacles the links must not touch.
        clearance: Security margin added to every robot-obstacle pair [m]
            (self pairs use margin 0).
        name: Display name.
        urdf_text: The URDF the model came from (kept so the robot can be
            rebuilt in another process).
        visual_model: Visual geometry for viewers; the collision geometry
            when ``None``.
        reference_posture: A posture to start from [rad], shape (n,): the
            loader's reference posture for example-robot-data arms; the
            model's neutral posture when ``None``.

    The collision pairs already in ``collision_model`` are taken as the arm's
    self-collision pairs (margin 0); one pair per robot geometry and obstacle
    is added to them (margin ``clearance``).

    Raises:
        FrameNotFound: If ``tip`` is not a frame of the model.
        RobotError: If the model is not a serial chain of revolute joints or
            the task space is unknown.
    """

    def __init__(
        self,
        model: pin.Model,
        collision_model: pin.GeometryModel,
        tip: str,
        space: str = "xyz",
        rotation_tool_world: np.ndarray | None = None,
        lower: Sequence[float] | None = None,
        upper: Sequence[float] | None = None,
        obstacles: Sequence[Obstacle] = (),
        clearance: float = 0.0,
        name: str = "robot",
        urdf_text: str | None = None,
        visual_model: pin.GeometryModel | None = None,
        reference_posture: Sequence[float] | None = None,
    ) -> None:
        if space not in TASK_SPACES:
            raise RobotError(f"unknown task space {space!r} (valid: xy, xyz, pose)")
        frames = [f.name for f in model.frames]
        if tip not in frames or not model.existFrame(tip):
            raise FrameNotFound(tip, frames[1:])
        self.model = model
        self.data = model.createData()
        self.name = name
        self.urdf_text = urdf_text
        self.tip = tip
        self.tip_frame_id = model.getFrameId(tip)
        self.chain = SerialChain(model, self.tip_frame_id)
        if space == "pose" and rotation_tool_world is None:
            rotation_tool_world = np.eye(3)
        self.space = TaskSpace(space, rotation_tool_world)
        self.joint_names = [model.names[j] for j in range(1, model.njoints)]
        self.lower = np.array(model.lowerPositionLimit if lower is None else lower)
        self.upper = np.array(model.upperPositionLimit if upper is None else upper)
        for label, lim in (("lower", self.lower), ("upper", self.upper)):
            if lim.shape != (self.n,):
                raise ShapeError(f"limits.{label}", f"({self.n},)", lim.shape)
        self.obstacles = list(obstacles)
        self.clearance = float(clearance)
        self.collision_model = collision_model.copy()
        self.visual_model = (collision_model if visual_model is None else visual_model).copy()
        self._robot_geometry_count = len(self.collision_model.geometryObjects)
        self._self_pair_count = len(self.collision_model.collisionPairs)
        q_ref = pin.neutral(model) if reference_posture is None else reference_posture
        self.reference_posture = np.array(q_ref, dtype=float)
        if self.reference_posture.shape != (self.n,):
            raise ShapeError("reference_posture", f"({self.n},)", self.reference_posture.shape)
        self._add_obstacles()
        self.collision_data = self.collision_model.createData()
        self._set_margins(self.collision_data)
        self._pool: pin.GeometryPool | None = None

    # -- construction ---------------------------------------------------------

    @classmethod
    def from_urdf_string(
        cls,
        urdf_text: str,
        tip: str,
        package_dirs: Sequence[str] = (),
        **kwargs: object,
    ) -> Robot:
        """Build from URDF text (plain data, so a worker process can do it).

        Args:
            urdf_text: The URDF XML.
            tip: Tip frame name.
            package_dirs: Directories to resolve ``package://`` mesh paths.
            **kwargs: Passed to :class:`Robot`.

        Raises:
            RobotError: If Pinocchio cannot parse the URDF.
        """
        with tempfile.NamedTemporaryFile("w", suffix=".urdf", delete=False) as fh:
            fh.write(urdf_text)
            tmp = fh.name
        try:
            return cls.from_urdf(tmp, tip, package_dirs, urdf_text=urdf_text, **kwargs)
        finally:
            os.unlink(tmp)

    @classmethod
    def from_urdf(
        cls,
        path: str | Path,
        tip: str,
        package_dirs: Sequence[str] = (),
        **kwargs: object,
    ) -> Robot:
        """Build from a URDF file.

        Raises:
            RobotError: If the file is missing or Pinocchio cannot parse it.
        """
        path = Path(path)
        if not path.is_file():
            raise RobotError(f"URDF file not found: {path}")
        dirs = [str(path.parent), *package_dirs]
        with _captured_stderr() as native:
            try:
                model = pin.buildModelFromUrdf(str(path))
                collision = pin.buildGeomFromUrdf(
                    model, str(path), pin.GeometryType.COLLISION, package_dirs=dirs
                )
                visual = pin.buildGeomFromUrdf(
                    model, str(path), pin.GeometryType.VISUAL, package_dirs=dirs
                )
            except (RuntimeError, ValueError) as exc:
                error: Exception | None = exc
            else:
                error = None
        if error is not None:
            detail = " ".join((str(error) + " " + native.text).split())
            raise RobotError(f"cannot parse URDF {path}: {detail}") from None
        kwargs.setdefault("name", model.name or path.stem)
        if "urdf_text" not in kwargs:
            kwargs["urdf_text"] = path.read_text()
        kwargs.setdefault("visual_model", visual)
        return cls(model, collision, tip, **kwargs)  # type: ignore[arg-type]

    @classmethod
    def from_xacro(
        cls,
        path: str | Path,
        tip: str,
        args: dict[str, str] | None = None,
        **kwargs: object,
    ) -> Robot:
        """Build from a xacro file, expanded with xacrodoc (no ROS needed).

        Relative ``xacro:include`` file names resolve against the directory of
        ``path``, as ROS xacro resolves them; ``$(find pkg)`` works for any
        package whose ``package.xml`` lies above ``path``.

        Args:
            path: The xacro file.
            tip: Tip frame name.
            args: Values of the file's ``<xacro:arg>`` directives.
            **kwargs: Passed to :class:`Robot`.

        Raises:
            RobotError: If the file is missing or xacro expansion fails.
        """
        path = Path(path).resolve()
        if not path.is_file():
            raise RobotError(f"xacro file not found: {path}")
        text = expand_xacro(path, args)
        kwargs.setdefault("name", path.name.split(".")[0])
        return cls.from_urdf_string(text, tip, **kwargs)  # type: ignore[arg-type]

    # -- sizes ----------------------------------------------------------------

    @property
    def n(self) -> int:
        """Number of joints (degrees of freedom)."""
        return self.chain.n

    @property
    def m(self) -> int:
        """Task dimension."""
        return self.space.dim

    @property
    def r(self) -> int:
        """Degree of redundancy ``n - m``."""
        return self.n - self.m

    @property
    def frame_names(self) -> list[str]:
        """Names of the model's frames (excluding the universe)."""
        return [f.name for f in self.model.frames][1:]

    # -- single posture (Pinocchio) -------------------------------------------

    def update(self, q: np.ndarray) -> None:
        """Run forward kinematics and Jacobians once for posture ``q``."""
        q = _check_batch("q", q, self.n)[0]
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)

    def tip_pose_world(self, q: np.ndarray) -> pin.SE3:
        """Tip placement in the world frame for posture ``q``."""
        self.update(q)
        return self.data.oMf[self.tip_frame_id].copy()

    def tip_position_world(self, q: np.ndarray) -> np.ndarray:
        """Tip position in the world [m], shape (3,)."""
        return np.array(self.tip_pose_world(q).translation)

    def task_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Task Jacobian (m, n) from Pinocchio, world-aligned."""
        self.update(q)
        jac = pin.getFrameJacobian(
            self.model, self.data, self.tip_frame_id, pin.LOCAL_WORLD_ALIGNED
        )
        return self.space.jacobian(jac[None])[0]

    @property
    def self_collision_pairs(self) -> list[tuple[str, str]]:
        """Names of the geometry pairs checked for self-collision (margin 0)."""
        return [self._pair_names(i) for i in range(self._self_pair_count)]

    @property
    def obstacle_collision_pairs(self) -> list[tuple[str, str]]:
        """Names of the robot-obstacle geometry pairs (margin ``clearance``)."""
        count = len(self.collision_model.collisionPairs)
        return [self._pair_names(i) for i in range(self._self_pair_count, count)]

    def in_collision(self, q: np.ndarray) -> bool:
        """Whether posture ``q`` touches itself or an obstacle (coal).

        Self pairs count with margin 0, robot-obstacle pairs with the
        ``clearance``.
        """
        q = _check_batch("q", q, self.n)[0]
        return bool(
            pin.computeCollisions(
                self.model,
                self.data,
                self.collision_model,
                self.collision_data,
                q,
                True,
            )
        )

    def obstacle_distance(self, q: np.ndarray) -> float:
        """Smallest distance between a link and an obstacle [m] (inf if none).

        Only robot-obstacle pairs count (not self pairs); the ``clearance`` is
        not subtracted. Negative when a link penetrates an obstacle.
        """
        q = _check_batch("q", q, self.n)[0]
        pairs = range(self._self_pair_count, len(self.collision_model.collisionPairs))
        if not pairs:
            return float("inf")
        pin.updateGeometryPlacements(
            self.model, self.data, self.collision_model, self.collision_data, q
        )
        return float(
            min(
                pin.computeDistance(self.collision_model, self.collision_data, i).min_distance
                for i in pairs
            )
        )

    # -- batches --------------------------------------------------------------

    def tip_positions_world(self, q_batch: np.ndarray) -> np.ndarray:
        """Tip positions (N, 3) for a batch, from Pinocchio (reference path)."""
        q_batch = _check_batch("Q", q_batch, self.n)
        return np.array([self.tip_position_world(q) for q in q_batch])

    def task_jacobians(self, q_batch: np.ndarray) -> np.ndarray:
        """Task Jacobians (N, m, n) for a batch, from Pinocchio."""
        q_batch = _check_batch("Q", q_batch, self.n)
        return np.array([self.task_jacobian(q) for q in q_batch])

    def task_values(self, q_batch: np.ndarray) -> np.ndarray:
        """Task coordinates of the tip (position part), (N, position_dim)."""
        q_batch = _check_batch("Q", q_batch, self.n)
        state = self.chain.evaluate(q_batch, jacobian=False)
        return state.tip_position_world[:, : self.space.position_dim]

    def within_limits(self, q_batch: np.ndarray, tol: float = 0.0) -> np.ndarray:
        """Whether each posture (N, n) respects the joint limits -> (N,)."""
        q_batch = _check_batch("Q", q_batch, self.n)
        return np.all((q_batch >= self.lower - tol) & (q_batch <= self.upper + tol), axis=1)

    def collisions(self, q_batch: np.ndarray) -> np.ndarray:
        """Collision status (N,) of a batch, in one Pinocchio call.

        A posture collides when any self pair touches (margin 0) or any
        robot-obstacle pair comes closer than the ``clearance``. Uses
        ``pin.computeCollisionsInParallel`` with a ``GeometryPool``.
        """
        q_batch = _check_batch("Q", q_batch, self.n)
        if not self.collision_model.collisionPairs or len(q_batch) == 0:
            return np.zeros(len(q_batch), dtype=bool)
        if self._pool is None:
            self._pool = pin.GeometryPool(self.model, self.collision_model, 1)
            for gdata in self._pool.getGeometryDatas():
                self._set_margins(gdata)
        q_cols = np.asfortranarray(q_batch.T)
        return np.asarray(pin.computeCollisionsInParallel(1, self._pool, q_cols, True), dtype=bool)

    # -- internals ------------------------------------------------------------

    def _add_obstacles(self) -> None:
        """Add the obstacles and one pair per robot geometry and obstacle.

        Against a half-space a mesh is paired through the point set of its
        vertices (a ``coal.Convex``): whether, and by how much, a set of
        points lies beyond a plane depends on its extreme vertex only, so the
        answer is the mesh's, and coal finds it without walking the mesh's
        bounding-volume tree (about 25 times faster).
        """
        robot_ids = list(range(self._robot_geometry_count))
        vertex_ids: list[int] | None = None
        self._twin_of: dict[int, int] = {}
        for index, obstacle in enumerate(self.obstacles):
            geometry, placement = obstacle.collision_geometry()
            obj = pin.GeometryObject(f"obstacle_{index}", 0, placement, geometry)
            gid = self.collision_model.addGeometryObject(obj)
            partners = robot_ids
            if obstacle.kind == "halfspace":
                if vertex_ids is None:
                    vertex_ids = self._add_vertex_sets()
                partners = vertex_ids
            for rid in partners:
                self.collision_model.addCollisionPair(pin.CollisionPair(rid, gid))

    def _add_vertex_sets(self) -> list[int]:
        """Point-set twins of the robot's meshes (for half-space pairs).

        Returns:
            Per robot geometry, the index of its twin (itself when not a mesh).
        """
        ids = []
        for rid in range(self._robot_geometry_count):
            obj = self.collision_model.geometryObjects[rid]
            geometry = obj.geometry
            if not isinstance(geometry, coal.BVHModelBase) or geometry.num_vertices == 0:
                ids.append(rid)
                continue
            if geometry.convex is None:
                geometry.buildConvexRepresentation(False)
            twin = pin.GeometryObject(
                name=f"{obj.name}_vertices",
                parent_frame=int(obj.parentFrame),
                parent_joint=int(obj.parentJoint),
                collision_geometry=geometry.convex,
                placement=obj.placement,
            )
            tid = self.collision_model.addGeometryObject(twin)
            self._twin_of[tid] = rid
            ids.append(tid)
        return ids

    def _set_margins(self, gdata: pin.GeometryData) -> None:
        """Margin 0 on self pairs, ``clearance`` on robot-obstacle pairs."""
        for index, request in enumerate(gdata.collisionRequests):
            request.security_margin = self.clearance if index >= self._self_pair_count else 0.0

    def _pair_names(self, index: int) -> tuple[str, str]:
        """Geometry names of pair ``index`` (a mesh's vertex twin by the mesh's name)."""
        pair = self.collision_model.collisionPairs[index]
        objects = self.collision_model.geometryObjects
        first = self._twin_of.get(pair.first, pair.first)
        second = self._twin_of.get(pair.second, pair.second)
        return objects[first].name, objects[second].name

    def __repr__(self) -> str:
        return (
            f"Robot(name={self.name!r}, n={self.n}, tip={self.tip!r}, "
            f"space={self.space.name!r}, obstacles={len(self.obstacles)})"
        )


@contextlib.contextmanager
def _working_directory(directory: Path) -> Iterator[None]:
    """Run a block in ``directory`` (xacrodoc resolves includes against it)."""
    saved = os.getcwd()
    os.chdir(directory)
    try:
        yield
    finally:
        os.chdir(saved)


def expand_xacro(path: str | Path, args: dict[str, str] | None = None) -> str:
    """Expand a xacro file to URDF text with xacrodoc.

    Raises:
        RobotError: If expansion fails (the message carries xacro's reason).
    """
    from xacrodoc import XacroDoc

    path = Path(path).resolve()
    try:
        with _working_directory(path.parent):
            doc = XacroDoc.from_file(str(path), subargs=dict(args or {}))
            return str(doc.to_urdf_string())
    except Exception as exc:  # xacro and xacrodoc raise assorted types
        detail = " ".join(str(exc).split())
        raise RobotError(f"cannot expand xacro {path}: {detail}") from None


def _lock_joints_off_chain(
    model: pin.Model,
    collision: pin.GeometryModel,
    visual: pin.GeometryModel,
    tip: str,
    q_lock: np.ndarray | None = None,
) -> tuple[pin.Model, pin.GeometryModel, pin.GeometryModel]:
    """Reduce a model to the chain of joints from the root to ``tip``.

    Joints off that chain (gripper fingers, other branches) are locked with
    ``pin.buildReducedModel`` at ``q_lock`` (the neutral posture when
    ``None``). Frames, and the geometry of the locked links, are kept.
    """
    frame = model.frames[model.getFrameId(tip)]
    chain = set()
    joint = int(frame.parentJoint)
    while joint > 0:
        chain.add(joint)
        joint = int(model.parents[joint])
    locked = [j for j in range(1, model.njoints) if j not in chain]
    if not locked:
        return model, collision, visual
    q0 = pin.neutral(model) if q_lock is None else np.asarray(q_lock, dtype=float)
    reduced, (geom, vis) = pin.buildReducedModel(model, [collision, visual], locked, q0)
    return reduced, geom, vis


def _set_self_collision_pairs(
    model: pin.Model, collision: pin.GeometryModel, srdf_path: str | None
) -> None:
    """Replace the pairs of ``collision`` by the arm's self-collision pairs.

    Every pair of geometries on different joints
    (``GeometryModel.addAllCollisionPairs``), minus the pairs the SRDF's
    ``disable_collisions`` entries name (adjacent links, pairs that never
    touch). Without an SRDF the arm gets no self pairs: which links touch by
    design is unknown then.
    """
    collision.removeAllCollisionPairs()
    if srdf_path is None:
        return
    collision.addAllCollisionPairs()
    pin.removeCollisionPairs(model, collision, srdf_path, False)


@dataclass(frozen=True)
class _ExampleRobot:
    """What one example-robot-data loader delivers (cached, copied on use)."""

    model: pin.Model
    collision: pin.GeometryModel
    visual: pin.GeometryModel
    srdf_path: str | None
    reference: np.ndarray


@functools.lru_cache(maxsize=8)
def _load_example(name: str) -> _ExampleRobot:
    """Run the example-robot-data loader ``name`` once (meshes are parsed here)."""
    from example_robot_data import robots_loader

    with _captured_stderr() as native:
        try:
            inst = robots_loader.loader(name)
        except Exception as exc:  # the loaders raise assorted types (OSError, ValueError)
            error: Exception | None = exc
        else:
            error = None
    if error is not None:
        detail = " ".join((str(error) + " " + native.text).split())
        raise RobotError(f"cannot load example-robot-data model {name!r}: {detail}") from None
    srdf_path = None
    if inst.srdf_filename:  # from the class: some loaders reset inst.srdf_path
        srdf_path = str(Path(inst.model_path, inst.path, inst.srdf_subpath, inst.srdf_filename))
        if not Path(srdf_path).is_file():  # pragma: no cover - a broken installation
            srdf_path = None
    wrapper = inst.robot
    return _ExampleRobot(
        wrapper.model,
        wrapper.collision_model,
        wrapper.visual_model,
        srdf_path,
        np.array(wrapper.q0, dtype=float),
    )


def example_robot_names() -> list[str]:
    """Names of the example-robot-data models, sorted."""
    from example_robot_data import robots_loader

    return sorted(robots_loader.ROBOTS)


def load_example_robot(name: str, tip: str, **kwargs: object) -> Robot:
    """Load an arm from example-robot-data by name.

    The arm keeps its own joint limits and collision geometry (meshes through
    coal). Joints that are not on the chain from the root to ``tip`` are
    locked at the loader's reference posture. Its self-collision pairs are
    every pair of geometries on different joints minus the pairs its SRDF
    disables (none without an SRDF). The loader's reference posture, reduced
    to the chain, becomes :attr:`Robot.reference_posture`.

    Args:
        name: Model name, one of :func:`example_robot_names` (e.g. ``"panda"``).
        tip: Tip frame name (e.g. ``"panda_hand_tcp"``).
        **kwargs: Passed to :class:`Robot`.

    Raises:
        RobotError: If the name is unknown (the message lists the names) or
            the loader fails.
        FrameNotFound: If ``tip`` is not a frame of the model.
    """
    names = example_robot_names()
    if name not in names:
        raise RobotError(f"unknown example-robot-data model {name!r} (valid: {', '.join(names)})")
    loaded = _load_example(name)
    model = pin.Model(loaded.model)
    if not model.existFrame(tip):
        raise FrameNotFound(tip, [f.name for f in model.frames][1:])
    model, collision, visual = _lock_joints_off_chain(
        model, loaded.collision.copy(), loaded.visual.copy(), tip, loaded.reference
    )
    _set_self_collision_pairs(model, collision, loaded.srdf_path)
    reference = np.array(
        [
            loaded.reference[loaded.model.joints[loaded.model.getJointId(j)].idx_q]
            for j in list(model.names)[1:]
        ]
    )
    kwargs.setdefault("name", name)
    kwargs.setdefault("visual_model", visual)
    kwargs.setdefault("reference_posture", reference)
    return Robot(model, collision, tip, **kwargs)  # type: ignore[arg-type]
