"""An arm in a task's world: the arm, its task space, limits and obstacles.

:class:`Robot` combines an :class:`~ftp.model.arm.Arm` (built once from its
robot file and shared) with what a task adds: the task space, limits
overrides, the obstacles and the clearance. It answers, for one posture
(through Pinocchio) or a batch ``Q`` of shape ``(N, n)`` (through the
vectorised :class:`~ftp.model.kinematics.SerialChain`): tip pose, task
Jacobian, task values and joint-limit status. Its collision geometry and
obstacles are a :class:`~ftp.model.collision.CollisionWorld`
(``robot.world``); loading an arm from a URDF, a xacro file or
example-robot-data is :mod:`ftp.model.loaders`. Derived state (limits
overrides, the collision world) lives on these objects, never on
``pin.Model``.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from ..exceptions import FtpError, RobotError, ShapeError
from .arm import Arm
from .collision import CollisionWorld
from .kinematics import SerialChain, check_batch
from .obstacles import Obstacle
from .task_space import TaskSpace, make_task_space

__all__ = ["Robot"]


class Robot:
    """An arm with a task space, joint limits and obstacles: what a task plans on.

    Args:
        arm: The arm (shared, not modified).
        space: The task space (:class:`~ftp.model.task_space.TaskSpace`), or
            its name, one of :data:`~ftp.model.task_space.TASK_SPACES` (with
            its default parameters).
        rotation_tool_world: Tool orientation for ``space = "pose"`` given
            by name (identity when ``None``).
        lower: Lower joint limits [rad]; the arm's when ``None`` (``-inf``
            for a continuous joint).
        upper: Upper joint limits [rad]; the arm's when ``None`` (``+inf``
            for a continuous joint).
        obstacles: Obstacles the links must not touch.
        clearance: Security margin added to every robot-obstacle pair [m]
            (self pairs use margin 0).
        velocity_limit: Joint velocity limits [rad/s], one per joint or one
            for all (``inf``: no limit); the arm's when ``None``.
        acceleration_limit: Joint acceleration limits [rad/s^2], one per
            joint or one for all (``inf``: no limit); none when ``None`` (a
            URDF gives no acceleration limit).

    The arm's collision model, the obstacles and the clearance become
    :attr:`world`, a :class:`~ftp.model.collision.CollisionWorld`: the arm's
    self-collision pairs (margin 0), and one pair per robot geometry and
    obstacle (margin ``clearance``). Collision queries go through it
    (``robot.world.collisions(Q)``).

    Attributes:
        arm: The arm.
        space: The task space.
        lower: Lower joint limits [rad], shape (n,).
        upper: Upper joint limits [rad], shape (n,).
        velocity_limit: Joint velocity limits [rad/s], shape (n,) (``inf``:
            no limit for that joint).
        acceleration_limit: Joint acceleration limits [rad/s^2], shape (n,)
            (``inf``: no limit for that joint).
        world: The arm's collision geometry and obstacles.
        data: Pinocchio data of the arm's model, this robot's own.

    Raises:
        RobotError: If the task space is unknown.
        ShapeError: If a limits override does not have one value per joint.
    """

    def __init__(
        self,
        arm: Arm,
        space: str | TaskSpace = "xyz",
        rotation_tool_world: np.ndarray | None = None,
        lower: Sequence[float] | None = None,
        upper: Sequence[float] | None = None,
        obstacles: Sequence[Obstacle] = (),
        clearance: float = 0.0,
        velocity_limit: Sequence[float] | np.ndarray | None = None,
        acceleration_limit: Sequence[float] | np.ndarray | None = None,
    ) -> None:
        if not isinstance(space, TaskSpace):
            try:
                space = make_task_space(space, rotation_tool_world)
            except FtpError as exc:
                raise RobotError(str(exc)) from None
        self.arm = arm
        self.data = arm.model.createData()
        self.space = space
        self.lower = np.array(arm.lower if lower is None else lower)
        self.upper = np.array(arm.upper if upper is None else upper)
        for label, lim in (("lower", self.lower), ("upper", self.upper)):
            if lim.shape != (self.n,):
                raise ShapeError(f"limits.{label}", f"({self.n},)", lim.shape)
        velocity = arm.velocity_limit if velocity_limit is None else velocity_limit
        self.velocity_limit = self._per_joint(velocity, "limits.velocity_deg_s")
        acceleration = np.inf if acceleration_limit is None else acceleration_limit
        self.acceleration_limit = self._per_joint(acceleration, "limits.acceleration_deg_s2")
        self.world = CollisionWorld(
            arm.model, arm.collision_model, obstacles, clearance, arm.self_pairs_origin
        )

    def without_velocity_limits(self) -> Robot:
        """This robot with no joint velocity limit (``inf``), all else shared.

        What ``duration = "shortest"`` plans its first trajectory on: the
        trajectory whose chords then set the duration
        (:func:`ftp.pipeline.with_shortest_duration`).
        """
        unlimited = copy.copy(self)
        unlimited.data = self.arm.model.createData()
        unlimited.velocity_limit = np.full(self.n, np.inf)
        return unlimited

    def _per_joint(self, values: float | Sequence[float] | np.ndarray, field: str) -> np.ndarray:
        """One value per joint (n,) from one for all or one per joint.

        Raises:
            ShapeError: If ``values`` is neither (1,) nor (n,), naming ``field``.
        """
        array = np.atleast_1d(np.array(values, dtype=float))
        if array.shape == (1,):
            array = np.full(self.n, array[0])
        if array.shape != (self.n,):
            raise ShapeError(field, f"({self.n},) or (1,)", array.shape)
        return array

    # -- the arm's ------------------------------------------------------------

    @property
    def model(self) -> pin.Model:
        """The arm's Pinocchio kinematic model."""
        return self.arm.model

    @property
    def chain(self) -> SerialChain:
        """The arm's vectorised forward kinematics of the tip."""
        return self.arm.chain

    @property
    def name(self) -> str:
        """The arm's display name."""
        return self.arm.name

    @property
    def urdf_text(self) -> str | None:
        """The URDF the arm came from, or ``None``."""
        return self.arm.urdf_text

    @property
    def tip(self) -> str:
        """Name of the tip frame."""
        return self.arm.tip

    @property
    def tip_frame_id(self) -> int:
        """Index of the tip frame in the model."""
        return int(self.arm.tip_frame_id)

    @property
    def joint_names(self) -> list[str]:
        """The joints' URDF names, in model order."""
        return self.arm.joint_names

    @property
    def continuous_joints(self) -> list[str]:
        """The joints without limits in this task (continuous joints: their angles wrap)."""
        return [
            name
            for name, low, high in zip(self.joint_names, self.lower, self.upper)
            if low == -np.inf and high == np.inf
        ]

    @property
    def visual_model(self) -> pin.GeometryModel:
        """Visual geometry for viewers."""
        return self.arm.visual_model

    @property
    def reference_posture(self) -> np.ndarray:
        """A posture to start from [rad], shape (n,)."""
        return self.arm.reference_posture

    # -- sizes ----------------------------------------------------------------

    @property
    def n(self) -> int:
        """Number of joints (degrees of freedom)."""
        return self.arm.n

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
        return self.arm.frame_names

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
