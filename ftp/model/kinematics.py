"""Vectorised forward kinematics and Jacobians of a serial chain of revolute joints.

Pinocchio evaluates one posture per call. The planner evaluates thousands of
postures per path step, so its hot loops use this evaluator instead: it is built
from the joint placements, joint axes and tip-frame placement of the Pinocchio
model and evaluates a whole batch ``Q`` of shape ``(N, n)`` in a compiled loop
(:func:`ftp.kernels.chain_kernel`, large batches over threads). Pinocchio
stays the reference: ``tests/test_kinematics.py`` checks both against each other
to 1e-12.

For joint ``i`` with placement :math:`(R^0_i, t^0_i)` in its parent and unit
axis :math:`a_i` (in its own frame),

.. math::

    R_i = R_{i-1} R^0_i \\exp([a_i]_\\times q_i), \\qquad
    o_i = o_{i-1} + R_{i-1} t^0_i,

the tip is :math:`o_{tip} = o_n + R_n t_{tip}`, and the world-aligned Jacobian
columns are :math:`J^{lin}_i = z_i \\times (o_{tip} - o_i)`,
:math:`J^{ang}_i = z_i` with :math:`z_i = R_i a_i`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from .. import kernels
from ..exceptions import RobotError, ShapeError

__all__ = ["SerialChain", "ChainState", "ChainArrays", "check_batch", "joint_kind"]

_AXES = {
    "JointModelRX": np.array([1.0, 0.0, 0.0]),
    "JointModelRY": np.array([0.0, 1.0, 0.0]),
    "JointModelRZ": np.array([0.0, 0.0, 1.0]),
}


#: Pinocchio's joint types the chain does not take, in a URDF's words.
_KIND_WORDS = {
    "JointModelRUBX": "continuous",
    "JointModelRUBY": "continuous",
    "JointModelRUBZ": "continuous",
    "JointModelRevoluteUnboundedUnaligned": "continuous",
    "JointModelPX": "prismatic",
    "JointModelPY": "prismatic",
    "JointModelPZ": "prismatic",
    "JointModelPrismaticUnaligned": "prismatic",
    "JointModelFreeFlyer": "floating",
    "JointModelPlanar": "planar",
    "JointModelSpherical": "spherical",
    "JointModelSphericalZYX": "spherical",
    "JointModelMimic": "mimic",
}


def joint_kind(shortname: str) -> str:
    """A Pinocchio joint type (``JointModelPZ``) in a URDF's words (``prismatic``).

    Revolute joints (``JointModelRX``, ``RY``, ``RZ``, ``RevoluteUnaligned``)
    are ``revolute``; a type without a URDF word keeps Pinocchio's name.
    """
    if shortname in _AXES or shortname == "JointModelRevoluteUnaligned":
        return "revolute"
    return _KIND_WORDS.get(shortname, shortname)


def check_batch(name: str, q_batch: np.ndarray, n: int) -> np.ndarray:
    """A batch of postures as a float array (N, n); one posture (n,) becomes (1, n).

    Raises:
        ShapeError: If the batch is not of shape (N, n) (``name`` in the message).
    """
    q_batch = np.asarray(q_batch, dtype=float)
    if q_batch.ndim == 1:
        q_batch = q_batch[None, :]
    if q_batch.ndim != 2 or q_batch.shape[1] != n:
        raise ShapeError(name, f"(N, {n})", q_batch.shape)
    return q_batch


@dataclass(frozen=True)
class ChainState:
    """Batched kinematic state of a chain.

    Attributes:
        tip_rotation_world: Tip orientations, shape ``(N, 3, 3)``.
        tip_position_world: Tip positions [m], shape ``(N, 3)``.
        jacobian_world: World-aligned tip Jacobians, shape ``(N, 6, n)``; rows
            0-2 linear [m/rad], rows 3-5 angular [rad/rad].
    """

    tip_rotation_world: np.ndarray
    tip_position_world: np.ndarray
    jacobian_world: np.ndarray


class ChainArrays(NamedTuple):
    """A chain as the compiled kernels read it (every joint re-based to turn about z).

    Attributes:
        rot0: Joint placement rotations (n, 3, 3).
        trans0: Joint placement translations (n, 3) [m].
        tip_rot: Tip placement rotation in the last joint's frame (3, 3).
        tip_trans: Tip placement translation (3,) [m].
    """

    rot0: np.ndarray
    trans0: np.ndarray
    tip_rot: np.ndarray
    tip_trans: np.ndarray


class SerialChain:
    """Batched kinematics of the serial chain from the root to a frame.

    Args:
        model: Pinocchio model whose joints, from the universe to the tip
            frame's parent joint, are all revolute (one degree of freedom each)
            and form one chain (joint ``i``'s parent is joint ``i - 1``).
        frame_id: Index of the tip frame in ``model.frames``.

    Raises:
        RobotError: If the model is not a serial chain of revolute joints.
    """

    def __init__(self, model: pin.Model, frame_id: int) -> None:
        frame = model.frames[frame_id]
        chain = []
        joint = int(frame.parentJoint)
        while joint > 0:
            chain.append(joint)
            joint = int(model.parents[joint])
        chain.reverse()
        if chain != list(range(1, model.njoints)):
            raise RobotError(
                "the tip frame's chain must contain every joint of the model "
                f"(chain {chain}, model has {model.njoints - 1} joints)"
            )
        rotations, translations, axes = [], [], []
        for j in chain:
            jm = model.joints[j]
            name = jm.shortname()
            if name in _AXES:
                axis = _AXES[name]
            elif name == "JointModelRevoluteUnaligned":
                axis = np.asarray(jm.extract().axis, dtype=float)
            else:
                kind = joint_kind(name)
                hint = (
                    " (build the model through ftp's loaders, which take continuous joints as "
                    "revolute joints without limits: ftp.model.continuous.revolute_model)"
                    if kind == "continuous"
                    else ""
                )
                raise RobotError(
                    f"joint {model.names[j]!r} is a {kind} joint; the planner takes "
                    f"revolute and continuous joints only{hint}"
                )
            placement = model.jointPlacements[j]
            rotations.append(np.array(placement.rotation))
            translations.append(np.array(placement.translation))
            axes.append(axis / np.linalg.norm(axis))
        self.n = len(chain)
        # Every joint becomes a rotation about z in a re-based frame: with B_i
        # mapping z onto axis a_i, R^0_i exp([a_i] q) = (R^0_i B_i) Rz(q) B_i^T,
        # and B_i^T is folded into the next placement (or the tip's).
        rot0, trans0 = [], []
        carry = np.eye(3)
        for rot, trans, axis in zip(rotations, translations, axes):
            basis = _basis_z_to(axis)
            rot0.append(carry @ rot @ basis)
            trans0.append(carry @ trans)
            carry = basis.T
        self._rot0 = np.array(rot0)  # (n, 3, 3)
        self._trans0 = np.array(trans0)  # (n, 3)
        self._tip_rot = carry @ np.array(frame.placement.rotation)
        self._tip_trans = carry @ np.array(frame.placement.translation)

    @property
    def kernel_arrays(self) -> ChainArrays:
        """The re-based joint placements and tip placement the kernels read."""
        return ChainArrays(self._rot0, self._trans0, self._tip_rot, self._tip_trans)

    def evaluate(
        self, q_batch: np.ndarray, jacobian: bool = True, rotation: bool = True
    ) -> ChainState:
        """Tip pose and (optionally) the world-aligned Jacobian for a batch.

        Args:
            q_batch: Joint angles [rad], shape ``(N, n)``.
            jacobian: Whether to compute the Jacobian (zeros otherwise).
            rotation: Whether to compute the tip orientation and the angular
                Jacobian rows (identity and zeros otherwise).

        Returns:
            The batched :class:`ChainState`.

        Raises:
            ShapeError: If the batch is not (N, n) (the kernel reads n columns).
        """
        q_batch = np.ascontiguousarray(check_batch("Q", q_batch, self.n), dtype=np.float64)
        batch = q_batch.shape[0]
        tip_rot = np.empty((batch, 3, 3)) if rotation else np.broadcast_to(np.eye(3), (batch, 3, 3))
        tip_pos = np.empty((batch, 3))
        jac = np.zeros((batch, 6, self.n))
        kernels.run_rows(
            kernels.chain_kernel,
            batch,
            q_batch,
            self._rot0,
            self._trans0,
            self._tip_rot,
            self._tip_trans,
            jacobian,
            rotation,
            tip_rot if rotation else _NO_ROTATION,
            tip_pos,
            jac,
        )
        return ChainState(tip_rot, tip_pos, jac)


#: Placeholder output of the chain kernel when no orientation is wanted.
_NO_ROTATION = np.empty((1, 3, 3))


def _basis_z_to(axis: np.ndarray) -> np.ndarray:
    """A rotation whose third column is the unit vector ``axis``."""
    z = axis / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])
