"""The robot's kinematic model: one object around a Pinocchio model and its data.

:class:`Robot` knows the tip frame, the joint limits, the task space, the
joint names and a reference posture, and answers, for one posture (through
Pinocchio) or a batch ``Q`` of shape ``(N, n)`` (through the vectorised
:class:`~ftp.model.kinematics.SerialChain`): tip pose, task Jacobian, task values
and joint-limit status. Its collision geometry and obstacles are a
:class:`~ftp.model.collision.CollisionWorld` (``robot.world``); loading an arm from
a URDF, a xacro file or example-robot-data is :mod:`ftp.model.loaders`. Derived
state (limits overrides, the collision world) lives on these objects, never
on ``pin.Model``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from ..exceptions import FrameNotFound, FtpError, RobotError, ShapeError
from .collision import CollisionWorld
from .kinematics import SerialChain, check_batch
from .obstacles import Obstacle
from .task_space import TaskSpace, make_task_space

__all__ = ["Robot"]


class Robot:
    """A serial arm of revolute joints with a tip frame and a task space.

    Args:
        model: Pinocchio kinematic model (revolute joints only).
        collision_model: Its collision geometry (coal through Pinocchio).
        tip: Name of the tip frame.
        space: The task space (:class:`~ftp.model.task_space.TaskSpace`), or its
            name, one of :data:`~ftp.model.task_space.TASK_SPACES` (with its default
            parameters).
        rotation_tool_world: Tool orientation for ``space = "pose"`` given
            by name (identity when ``None``).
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

    The collision model, the obstacles and the clearance become
    :attr:`world`, a :class:`~ftp.model.collision.CollisionWorld`: the pairs already
    in ``collision_model`` are the arm's self-collision pairs (margin 0), and
    one pair per robot geometry and obstacle is added (margin ``clearance``).
    Collision queries go through it (``robot.world.collisions(Q)``).

    Attributes:
        world: The arm's collision geometry and obstacles.
        visual_model: Visual geometry for viewers.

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
        space: str | TaskSpace = "xyz",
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
        if not isinstance(space, TaskSpace):
            try:
                space = make_task_space(space, rotation_tool_world)
            except FtpError as exc:
                raise RobotError(str(exc)) from None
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
        self.space = space
        self.joint_names = [model.names[j] for j in range(1, model.njoints)]
        self.lower = np.array(model.lowerPositionLimit if lower is None else lower)
        self.upper = np.array(model.upperPositionLimit if upper is None else upper)
        for label, lim in (("lower", self.lower), ("upper", self.upper)):
            if lim.shape != (self.n,):
                raise ShapeError(f"limits.{label}", f"({self.n},)", lim.shape)
        self.visual_model = (collision_model if visual_model is None else visual_model).copy()
        q_ref = pin.neutral(model) if reference_posture is None else reference_posture
        self.reference_posture = np.array(q_ref, dtype=float)
        if self.reference_posture.shape != (self.n,):
            raise ShapeError("reference_posture", f"({self.n},)", self.reference_posture.shape)
        self.world = CollisionWorld(model, collision_model, obstacles, clearance)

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
        q = check_batch("q", q, self.n)[0]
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
        rotation = np.array(self.data.oMf[self.tip_frame_id].rotation)
        return self.space.jacobian(jac[None], rotation[None])[0]

    # -- batches --------------------------------------------------------------

    def tip_positions_world(self, q_batch: np.ndarray) -> np.ndarray:
        """Tip positions (N, 3) for a batch, from Pinocchio (reference path)."""
        q_batch = check_batch("Q", q_batch, self.n)
        return np.array([self.tip_position_world(q) for q in q_batch])

    def task_jacobians(self, q_batch: np.ndarray) -> np.ndarray:
        """Task Jacobians (N, m, n) for a batch, from Pinocchio."""
        q_batch = check_batch("Q", q_batch, self.n)
        return np.array([self.task_jacobian(q) for q in q_batch])

    def task_values(self, q_batch: np.ndarray) -> np.ndarray:
        """Task coordinates of the tip (position part), (N, position_dim)."""
        q_batch = check_batch("Q", q_batch, self.n)
        state = self.chain.evaluate(q_batch, jacobian=False)
        return state.tip_position_world[:, : self.space.position_dim]

    def within_limits(self, q_batch: np.ndarray, tol: float = 0.0) -> np.ndarray:
        """Whether each posture (N, n) respects the joint limits -> (N,)."""
        q_batch = check_batch("Q", q_batch, self.n)
        return np.all((q_batch >= self.lower - tol) & (q_batch <= self.upper + tol), axis=1)

    def __repr__(self) -> str:
        return (
            f"Robot(name={self.name!r}, n={self.n}, tip={self.tip!r}, "
            f"space={self.space.name!r}, obstacles={len(self.world.obstacles)})"
        )
