"""Task-space error and Jacobian of one posture, compiled (the kernels' task spaces).

The kinds the kernels evaluate themselves
(:attr:`ftp.model.task_space.TaskSpace.kernel_kind`): a position, a pose
(position, then the log map of the rotation error) and a tool axis's
direction; :func:`evaluate_task` runs the chain, then the task error, for
the alternate-trajectory and projection kernels.
"""

from __future__ import annotations

import math

import numpy as np

from .chain import chain_one
from .jit import inline, jit
from .rotation import rotvec_one

__all__ = ["KIND_POSITION", "KIND_POSE", "KIND_AXIS", "work_arrays", "evaluate_task"]

#: Task-space kinds the alternate-trajectory kernel evaluates itself
#: (:attr:`ftp.model.task_space.TaskSpace.kernel_kind`).
KIND_POSITION = 0  # the first position_dim coordinates of the tip position
KIND_POSE = 1  # position, then log(R_d R^T) with the angular Jacobian rows
KIND_AXIS = 2  # position, then the tool axis's direction error (ftp.model.task_space.ToolAxis)


@inline
def _angle_over_sine(s: float, c: float) -> float:  # pragma: no cover - compiled
    """:math:`\\operatorname{atan2}(s, c) / s`, by its series near s = 0, c > 0 (ToolAxis)."""
    if s < 1e-4 and c > 0.0:
        q = (s / c) ** 2
        return (1.0 - q / 3.0 + q * q / 5.0) / c
    return math.atan2(s, c) / max(s, 1e-300)


@inline
def _gain_slope(s: float, c: float) -> float:  # pragma: no cover - compiled
    """:math:`(c s / (s^2 + c^2) - \\vartheta) / s^3`, by its series near s = 0, c > 0."""
    if s < 1e-4 and c > 0.0:
        return -2.0 / (3.0 * c**3) + 0.8 * s * s / c**5
    s_safe = max(s, 1e-100)
    return (c * s_safe / (s_safe * s_safe + c * c) - math.atan2(s_safe, c)) / s_safe**3


@jit
def _pose_rows(
    norm2: float,
    position_dim: int,
    rotation_goal: np.ndarray,
    tip_rot: np.ndarray,
    jac6: np.ndarray,
    rel: np.ndarray,
    err: np.ndarray,
    task_jac: np.ndarray,
) -> float:  # pragma: no cover - compiled
    """A pose's rotation rows: :math:`\\log(R_d R^T)^\\vee` and the angular Jacobian.

    Returns ``norm2`` (the position rows' :math:`|e|^2`) plus the rotation
    rows', summed in the order the inlined code did.

    Not inlined (a call, compiled once for every kernel): a position task
    never runs it, and the pose's arithmetic outweighs the call.
    """
    n = jac6.shape[1]
    for a in range(3):
        for b in range(3):
            rel[a, b] = (
                rotation_goal[a, 0] * tip_rot[b, 0]
                + rotation_goal[a, 1] * tip_rot[b, 1]
                + rotation_goal[a, 2] * tip_rot[b, 2]
            )
    rotvec_one(rel, err[position_dim:])
    for a in range(3):
        e = err[position_dim + a]
        norm2 += e * e
        for k in range(n):
            task_jac[position_dim + a, k] = jac6[3 + a, k]
    return norm2


@jit
def _axis_rows(
    norm2: float,
    position_dim: int,
    rotation_goal: np.ndarray,
    tip_rot: np.ndarray,
    jac6: np.ndarray,
    err: np.ndarray,
    task_jac: np.ndarray,
) -> float:  # pragma: no cover - compiled
    """A tool axis's two direction rows (:class:`ftp.model.task_space.ToolAxis`).

    Returns ``norm2`` plus the direction rows' :math:`|e|^2`; not inlined,
    as :func:`_pose_rows`.
    """
    n = jac6.shape[1]
    # rotation_goal rows: the tool axis t (tip frame), u, v, d (world; u x v = d)
    ax = tip_rot[0, 0] * rotation_goal[0, 0] + tip_rot[0, 1] * rotation_goal[0, 1]
    ax += tip_rot[0, 2] * rotation_goal[0, 2]
    ay = tip_rot[1, 0] * rotation_goal[0, 0] + tip_rot[1, 1] * rotation_goal[0, 1]
    ay += tip_rot[1, 2] * rotation_goal[0, 2]
    az = tip_rot[2, 0] * rotation_goal[0, 0] + tip_rot[2, 1] * rotation_goal[0, 1]
    az += tip_rot[2, 2] * rotation_goal[0, 2]
    ux, uy, uz = rotation_goal[1, 0], rotation_goal[1, 1], rotation_goal[1, 2]
    vx, vy, vz = rotation_goal[2, 0], rotation_goal[2, 1], rotation_goal[2, 2]
    dx, dy, dz = rotation_goal[3, 0], rotation_goal[3, 1], rotation_goal[3, 2]
    along_u = ax * ux + ay * uy + az * uz
    along_v = ax * vx + ay * vy + az * vz
    w0, w1 = along_v, -along_u  # (u, v) components of a x d
    sine = math.hypot(along_u, along_v)
    cosine = ax * dx + ay * dy + az * dz
    flipped = sine < 1e-300 and cosine <= 0.0
    gain = _angle_over_sine(sine, cosine)
    if flipped:
        err[position_dim], err[position_dim + 1] = math.pi, 0.0
    else:
        err[position_dim], err[position_dim + 1] = gain * w0, gain * w1
    norm2 += err[position_dim] ** 2 + err[position_dim + 1] ** 2
    curvature = _gain_slope(sine, cosine)
    radius2 = sine * sine + cosine * cosine
    for k in range(n):
        if flipped:
            task_jac[position_dim, k] = 0.0
            task_jac[position_dim + 1, k] = 0.0
            continue
        ox, oy, oz = jac6[3, k], jac6[4, k], jac6[5, k]
        # a' = omega_k x a
        bx = oy * az - oz * ay
        by = oz * ax - ox * az
        bz = ox * ay - oy * ax
        wd0 = vx * bx + vy * by + vz * bz
        wd1 = -(ux * bx + uy * by + uz * bz)
        cd = dx * bx + dy * by + dz * bz
        wwd = w0 * wd0 + w1 * wd1
        common = curvature * wwd - cd / radius2
        task_jac[position_dim, k] = -(gain * wd0 + w0 * common)
        task_jac[position_dim + 1, k] = -(gain * wd1 + w1 * common)
    return norm2


@inline
def _task_one(
    kind: int,
    position_dim: int,
    rotation_goal: np.ndarray,
    target: np.ndarray,
    tip_rot: np.ndarray,
    tip_pos: np.ndarray,
    jac6: np.ndarray,
    rel: np.ndarray,
    err: np.ndarray,
    task_jac: np.ndarray,
) -> float:  # pragma: no cover - compiled
    """Task error and Jacobian of one posture (see :mod:`ftp.model.task_space`); returns |e|."""
    n = jac6.shape[1]
    norm2 = 0.0
    for a in range(position_dim):
        err[a] = target[a] - tip_pos[a]
        norm2 += err[a] * err[a]
        for k in range(n):
            task_jac[a, k] = jac6[a, k]
    if kind == KIND_POSE:
        norm2 = _pose_rows(norm2, position_dim, rotation_goal, tip_rot, jac6, rel, err, task_jac)
    elif kind == KIND_AXIS:
        norm2 = _axis_rows(norm2, position_dim, rotation_goal, tip_rot, jac6, err, task_jac)
    return math.sqrt(norm2)


@inline
def work_arrays(n: int, dim: int) -> tuple[np.ndarray, ...]:  # pragma: no cover - compiled
    """Work arrays of :func:`evaluate_task` and :func:`~ftp.kernels.linalg.dls_one`.

    For n joints and task dimension dim, in this order:
    ``(rot, nxt, origins, axes, tip_rot, tip_pos, jac6, rel, err, task_jac, g, work, y)``.
    """
    return (
        np.empty((3, 3)),
        np.empty((3, 3)),
        np.empty((n, 3)),
        np.empty((n, 3)),
        np.empty((3, 3)),
        np.empty(3),
        np.zeros((6, n)),
        np.empty((3, 3)),
        np.empty(dim),
        np.empty((dim, n)),
        np.empty((dim, dim)),
        np.empty((dim, dim)),
        np.empty(dim),
    )


@inline
def evaluate_task(
    q: np.ndarray,
    target: np.ndarray,
    want_jacobian: bool,
    chain: tuple[np.ndarray, ...],
    kind: int,
    position_dim: int,
    rotation_goal: np.ndarray,
    s: tuple[np.ndarray, ...],
) -> float:  # pragma: no cover - compiled
    """Task error ``s[8]`` and Jacobian ``s[9]`` of one posture; returns |e|.

    ``chain`` is ``(rot0, trans0, tip_rot, tip_trans)``, ``s`` from :func:`work_arrays`.
    """
    chain_one(
        q, chain[0], chain[1], chain[2], chain[3], want_jacobian, kind != KIND_POSITION,
        s[0], s[1], s[2], s[3], s[4], s[5], s[6],
    )  # fmt: skip
    return _task_one(kind, position_dim, rotation_goal, target, s[4], s[5], s[6], s[7], s[8], s[9])
