"""The arm alone: its kinematic model, geometry, tip frame, joint limits and self pairs.

An :class:`Arm` is what a robot file describes, built once from its source
(:mod:`ftp.model.loaders`) and shared by every task planned on it: a sweep over
placements or obstacles builds the arm once per worker. What a task adds, the
task space, limits overrides, obstacles and clearance, is
:class:`~ftp.model.robot.Robot`, an arm in a task's world.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import pinocchio as pin

from ..exceptions import FrameNotFound, ShapeError
from .continuous import revolute_model
from .kinematics import SerialChain

__all__ = ["Arm", "NO_VELOCITY_LIMIT"]

#: A model's velocity limit from which it means none [rad/s] (a joint without
#: ``<limit>``: Pinocchio's largest double).
NO_VELOCITY_LIMIT = 1e30


class Arm:
    """A serial arm of revolute (and continuous) joints with a tip frame.

    A continuous joint is a revolute joint of one angle without limits
    (:mod:`ftp.model.continuous`): a model with Pinocchio's unbounded joints
    (``nq = 2``) is rebuilt so (joint and frame indices unchanged).

    Args:
        model: Pinocchio kinematic model (revolute and continuous joints).
        collision_model: Its collision geometry (coal through Pinocchio),
            with the arm's self-collision pairs set.
        tip: Name of the tip frame.
        name: Display name.
        urdf_text: The URDF the model came from (kept so the arm can be
            rebuilt in another process), or ``None``.
        visual_model: Visual geometry for viewers, or a function that builds
            it (called once, when a viewer first asks: visual meshes take
            most of a loader's time); the collision geometry when ``None``.
        reference_posture: A posture to start from [rad], shape (n,): the
            loader's reference posture for example-robot-data arms; the
            model's neutral posture when ``None``.
        self_pairs_origin: Where the self pairs came from (for ``ftp info``).

    Attributes:
        model: The kinematic model (not modified after construction).
        collision_model: The arm's geometry and self pairs (each task's
            collision world copies it).
        chain: The vectorised forward kinematics of the tip.
        joint_names: The joints' URDF names, in model order.
        lower: The model's lower joint limits [rad], shape (n,); ``-inf``
            for a continuous joint.
        upper: The model's upper joint limits [rad], shape (n,); ``+inf``
            for a continuous joint.
        velocity_limit: The model's joint velocity limits [rad/s], shape (n,)
            (the URDF's ``<limit velocity>``; ``inf`` where the URDF gives 0
            or has no ``<limit>``: no limit for that joint).
        continuous_joints: The continuous joints' names (no limits: angles wrap).

    Raises:
        FrameNotFound: If ``tip`` is not a frame of the model.
        RobotError: If the model is not a serial chain of revolute joints.
        ShapeError: If the reference posture does not have one angle per joint.
    """

    def __init__(
        self,
        model: pin.Model,
        collision_model: pin.GeometryModel,
        tip: str,
        name: str = "robot",
        urdf_text: str | None = None,
        visual_model: pin.GeometryModel | Callable[[], pin.GeometryModel] | None = None,
        reference_posture: Sequence[float] | np.ndarray | None = None,
        self_pairs_origin: str = "given with the collision model",
    ) -> None:
        frames = [f.name for f in model.frames]
        if tip not in frames or not model.existFrame(tip):
            raise FrameNotFound(tip, frames[1:])
        model = revolute_model(model).model
        self.model = model
        self.collision_model = collision_model
        self.name = name
        self.urdf_text = urdf_text
        self.tip = tip
        self.tip_frame_id = model.getFrameId(tip)
        self.chain = SerialChain(model, self.tip_frame_id)
        self.joint_names = [model.names[j] for j in range(1, model.njoints)]
        self.lower = np.array(model.lowerPositionLimit, dtype=float)
        self.upper = np.array(model.upperPositionLimit, dtype=float)
        velocity = np.array(model.velocityLimit, dtype=float)  # [rad/s], 0: none given
        given = (velocity > 0) & (velocity < NO_VELOCITY_LIMIT)
        self.velocity_limit = np.where(given, velocity, np.inf)
        self.continuous_joints = tuple(
            name
            for name, low, high in zip(self.joint_names, self.lower, self.upper)
            if low == -np.inf and high == np.inf
        )
        source = collision_model if visual_model is None else visual_model
        self._visual: pin.GeometryModel | Callable[[], pin.GeometryModel] = (
            source if callable(source) else source.copy()
        )
        q_ref = pin.neutral(model) if reference_posture is None else reference_posture
        self.reference_posture = np.array(q_ref, dtype=float)
        if self.reference_posture.shape != (self.n,):
            raise ShapeError("reference_posture", f"({self.n},)", self.reference_posture.shape)
        self.self_pairs_origin = self_pairs_origin

    @property
    def visual_model(self) -> pin.GeometryModel:
        """Visual geometry for viewers (built on first use when given as a function)."""
        if callable(self._visual):
            self._visual = self._visual()
        return self._visual

    @property
    def n(self) -> int:
        """Number of joints (degrees of freedom)."""
        return self.chain.n

    @property
    def frame_names(self) -> list[str]:
        """Names of the model's frames (excluding the universe)."""
        return [f.name for f in self.model.frames][1:]

    def __repr__(self) -> str:
        return f"Arm(name={self.name!r}, n={self.n}, tip={self.tip!r})"
