"""Continuous joints as revolute joints of one angle, without limits.

A URDF ``continuous`` joint is a revolute joint without position limits.
Pinocchio models it as an *unbounded* revolute joint (``JointModelRUBX``,
``RUBY``, ``RUBZ``, ``RevoluteUnboundedUnaligned``) whose configuration is
the point :math:`(\\cos\\theta, \\sin\\theta)` of the unit circle: ``nq = 2``,
``nv = 1``. The planner, the executor, the compiled kernels and the
trajectory files all work on one angle per joint, and the planner's
configuration space is already a torus (one angle per joint, wrapped into
:math:`[-\\pi, \\pi)` where postures are compared). So a continuous joint is
rebuilt, when the arm is built, as the bounded revolute joint about the same
axis (``RX``, ``RY``, ``RZ``, ``RevoluteUnaligned``, ``nq = nv = 1``) with
limits :math:`(-\\infty, +\\infty)`: the same motion, since both turn the
child by :math:`\\exp([a]_\\times \\theta)` about the axis :math:`a` at
:math:`\\theta = \\operatorname{atan2}(\\sin, \\cos)`, so the kinematics
agree with Pinocchio's own continuous model to rounding
(``tests/test_continuous.py``: 1e-12), and no limit check fires however far
the (unwrapped) angle turns.

The rebuilt model keeps every joint, frame and inertia in its index order,
so geometry models built for the original stay valid.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import pinocchio as pin

__all__ = [
    "UNBOUNDED_KINDS",
    "RevoluteModel",
    "angles_from_configuration",
    "continuous_joints",
    "revolute_model",
]

#: Pinocchio's unbounded revolute joints (a URDF ``continuous`` joint).
UNBOUNDED_KINDS = (
    "JointModelRUBX",
    "JointModelRUBY",
    "JointModelRUBZ",
    "JointModelRevoluteUnboundedUnaligned",
)
_BOUNDED = {
    "JointModelRUBX": pin.JointModelRX,
    "JointModelRUBY": pin.JointModelRY,
    "JointModelRUBZ": pin.JointModelRZ,
}


class RevoluteModel(NamedTuple):
    """A model whose continuous joints became revolute joints without limits.

    Attributes:
        model: The model (the original itself when it had none).
        continuous: The URDF names of the joints rebuilt, in model order.
    """

    model: pin.Model
    continuous: tuple[str, ...]


def continuous_joints(model: pin.Model) -> tuple[str, ...]:
    """Names of the model's unbounded revolute (continuous) joints, in model order."""
    return tuple(
        model.names[j]
        for j in range(1, model.njoints)
        if model.joints[j].shortname() in UNBOUNDED_KINDS
    )


def _bounded_joint(joint: pin.JointModel) -> pin.JointModel:
    """The bounded revolute joint about the axis of the unbounded ``joint``."""
    kind = joint.shortname()
    if kind in _BOUNDED:
        return _BOUNDED[kind]()
    axis = np.asarray(joint.extract().axis, dtype=float)
    return pin.JointModelRevoluteUnaligned(axis / np.linalg.norm(axis))


def revolute_model(model: pin.Model) -> RevoluteModel:
    """The model with each continuous joint rebuilt as a revolute joint of one angle.

    Every joint keeps its parent, placement, name, inertia and its effort,
    velocity, friction, damping and armature values; a rebuilt joint gets
    the position limits :math:`(-\\infty, +\\infty)` (it has none). Frames are
    copied in order, so joint and frame indices (and the geometry models
    that refer to them) are unchanged.

    Args:
        model: A Pinocchio model.

    Returns:
        The rebuilt model and the names of its continuous joints (the model
        itself, unchanged, when it has none).
    """
    names = continuous_joints(model)
    if not names:
        return RevoluteModel(model, ())
    out = pin.Model()
    out.name = model.name
    out.gravity = model.gravity
    for j in range(1, model.njoints):
        joint = model.joints[j]
        iq = slice(joint.idx_q, joint.idx_q + joint.nq)
        iv = slice(joint.idx_v, joint.idx_v + joint.nv)
        if joint.shortname() in UNBOUNDED_KINDS:
            new = _bounded_joint(joint)
            lower, upper = np.array([-np.inf]), np.array([np.inf])
            margin = np.zeros(1)
        else:
            new = joint
            lower = np.array(model.lowerPositionLimit[iq])
            upper = np.array(model.upperPositionLimit[iq])
            margin = np.array(model.positionLimitMargin[iq])
        added = out.addJoint(
            int(model.parents[j]),
            new,
            model.jointPlacements[j],
            model.names[j],
            np.array(model.lowerEffortLimit[iv]),
            np.array(model.upperEffortLimit[iv]),
            np.array(model.lowerVelocityLimit[iv]),
            np.array(model.upperVelocityLimit[iv]),
            lower,
            upper,
            margin,
            np.array(model.lowerDryFrictionLimit[iv]),
            np.array(model.upperDryFrictionLimit[iv]),
            np.array(model.damping[iv]),
        )
        out.inertias[added] = model.inertias[j]
        vi = slice(out.joints[added].idx_v, out.joints[added].idx_v + out.joints[added].nv)
        out.armature[vi] = model.armature[iv]
        out.rotorInertia[vi] = model.rotorInertia[iv]
        out.rotorGearRatio[vi] = model.rotorGearRatio[iv]
    for frame in list(model.frames)[1:]:
        out.addFrame(pin.Frame(frame), False)
    return RevoluteModel(out, names)


def angles_from_configuration(model: pin.Model, q: Sequence[float] | np.ndarray) -> np.ndarray:
    """One angle per joint from a configuration of ``model`` (continuous joints as cos, sin).

    Args:
        model: The model ``q`` belongs to (with its unbounded joints).
        q: Its configuration, shape ``(model.nq,)``.

    Returns:
        The angles [rad], shape ``(model.nv,)``: ``atan2(sin, cos)`` for a
        continuous joint, the coordinate itself for any other.
    """
    q = np.asarray(q, dtype=float)
    out = []
    for j in range(1, model.njoints):
        joint = model.joints[j]
        if joint.shortname() in UNBOUNDED_KINDS:
            out.append(float(np.arctan2(q[joint.idx_q + 1], q[joint.idx_q])))
        else:
            out.extend(q[joint.idx_q : joint.idx_q + joint.nq])
    return np.array(out, dtype=float)
