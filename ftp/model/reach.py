"""How far a joint's motion can move a geometry: posture-independent reach bounds.

For a serial (or tree) arm of revolute joints, turning joint :math:`k` by
:math:`\\delta` moves a point :math:`p` of the geometry it carries along an
arc about the joint's axis, of length :math:`r_k(p)\\,|\\delta|` with
:math:`r_k(p)` the distance from :math:`p` to the axis. That distance depends
on the posture, but it is bounded by one number :math:`\\rho_{g,k}` per
geometry :math:`g` and joint :math:`k` (see :func:`reach_bounds`), so between
any two postures :math:`q, q'`

.. math::

    \\| p(q') - p(q) \\| \\;\\le\\; \\sum_{k \\preceq m(g)} \\rho_{g,k}\\,
    |\\operatorname{wrap}(q'_k - q_k)|

for every point :math:`p` of :math:`g` (hanging on joint :math:`m(g)`; the
sum runs over :math:`m(g)` and the joints that support it). This is what lets
:meth:`ftp.model.collision.CollisionWorld.screen` skip coal for postures
provably far from every obstacle.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

__all__ = ["REVOLUTE_JOINTS", "geometry_radius", "reach_bounds", "supporting_joints"]

#: Pinocchio's bounded revolute joints (one angle each, ``nq = nv = 1``); a
#: continuous joint is rebuilt as one of them (:mod:`ftp.model.continuous`).
REVOLUTE_JOINTS = frozenset(
    {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"}
)


def supporting_joints(model: pin.Model, joint: int) -> list[int]:
    """The joints that move joint ``joint``'s body: itself and its ancestors (universe excluded).

    Returns:
        Joint indices (Pinocchio's), from ``joint`` down to the base.
    """
    chain = []
    while joint > 0:
        chain.append(joint)
        joint = int(model.parents[joint])
    return chain


def geometry_radius(geometry_object: pin.GeometryObject) -> float:
    """Largest distance from the parent joint's origin to a point of the geometry [m].

    With :math:`(R, t)` the geometry's placement in its joint's frame, and
    :math:`c`, :math:`r` the centre and radius of coal's local axis-aligned
    bounding box (``computeLocalAABB``: every point :math:`x` of the shape
    has :math:`\\|x - c\\| \\le r`), a point :math:`x` lies at
    :math:`\\|R x + t\\| \\le \\|R c + t\\| + \\|R (x - c)\\| \\le \\|R c + t\\| + r`
    from the joint's origin.
    """
    shape = geometry_object.geometry
    shape.computeLocalAABB()
    placement = geometry_object.placement
    centre = placement.rotation @ np.asarray(shape.aabb_center) + placement.translation
    return float(np.linalg.norm(centre) + shape.aabb_radius)


def reach_bounds(model: pin.Model, geometry_model: pin.GeometryModel) -> np.ndarray | None:
    """The reach bounds :math:`\\rho_{g,k}` (G, n) of every geometry and joint [m].

    Joint :math:`k` turns the geometry :math:`g` (on joint :math:`m`) about an
    axis through the joint's origin :math:`o_k`. Every point :math:`p` of
    :math:`g` is at most :math:`\\|p - o_k\\|` from that axis, and by the
    triangle inequality along the chain :math:`k = j_0, j_1, \\dots, j_s = m`

    .. math::

        \\|p - o_k\\| \\le \\sum_{i=1}^{s} \\|o_{j_i} - o_{j_{i-1}}\\|
        + \\|p - o_m\\|
        \\le \\sum_{i=1}^{s} \\|t_{j_i}\\| + \\|R c + t\\| + r
        =: \\rho_{g,k},

    where :math:`t_{j}` is the translation of joint :math:`j`'s placement in
    its parent's frame (``model.jointPlacements``: constant, the fixed joints
    and frames between two moving joints are folded into it by Pinocchio,
    and a revolute joint's own motion turns about its origin, so the
    distance between consecutive origins never changes) and the last term is
    :func:`geometry_radius`. :math:`\\rho_{g,k} = 0` for the joints that do
    not support :math:`g` (a geometry fixed to the world has a zero row: it
    never moves).

    Along the straight line :math:`q(s) = q + s\\,(q' - q)` the point moves
    at speed :math:`\\|\\dot p\\| = \\|\\sum_k \\omega_k \\times (p - a_k)\\,
    (q'_k - q_k)\\| \\le \\sum_k \\rho_{g,k} |q'_k - q_k|` (:math:`\\omega_k`
    the unit axis, :math:`a_k` a point on it), which integrates to the bound
    of the module docstring; since the arm's posture is :math:`2\\pi`-periodic
    in each angle (a continuous joint too), :math:`q'_k - q_k` can be wrapped
    into :math:`[-\\pi, \\pi]` first.

    Returns:
        ``rho`` (G, n) with G the geometries of ``geometry_model`` and n the
        joints' angles (``model.nq``), or ``None`` when a joint is not a
        one-angle revolute joint (the bound does not hold for a prism).
    """
    for joint in model.joints[1:]:
        if joint.shortname() not in REVOLUTE_JOINTS or joint.nq != 1:
            return None
    objects = geometry_model.geometryObjects
    rho = np.zeros((len(objects), model.nq))
    for index, obj in enumerate(objects):
        chain = supporting_joints(model, int(obj.parentJoint))
        if not chain:
            continue
        reach = geometry_radius(obj)
        for joint in chain:  # from the geometry's own joint down to the base
            rho[index, model.idx_qs[joint]] = reach
            reach += float(np.linalg.norm(model.jointPlacements[joint].translation))
    return rho
