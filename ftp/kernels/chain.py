"""Forward kinematics and the world-aligned Jacobian of a serial chain, compiled.

The chain is the one :class:`ftp.model.kinematics.SerialChain` builds: every
joint re-based to turn about its own z axis. ``tests/test_kinematics.py``
and ``tests/test_kernels.py`` check it against Pinocchio to 1e-12 on every
shipped arm.
"""

from __future__ import annotations

import math

import numpy as np

from .jit import inline, jit

__all__ = ["chain_one", "chain_kernel"]


@inline
def chain_one(
    q: np.ndarray,
    rot0: np.ndarray,
    trans0: np.ndarray,
    tip_rot: np.ndarray,
    tip_trans: np.ndarray,
    want_jacobian: bool,
    want_rotation: bool,
    rot: np.ndarray,
    nxt: np.ndarray,
    origins: np.ndarray,
    axes: np.ndarray,
    out_rot: np.ndarray,
    out_pos: np.ndarray,
    out_jac: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """Tip pose and world-aligned Jacobian (6, n) of one posture ``q`` (n,).

    ``rot``, ``nxt`` (3, 3), ``origins``, ``axes`` (n, 3) are scratch.
    """
    n = q.shape[0]
    pos0 = 0.0
    pos1 = 0.0
    pos2 = 0.0
    for a in range(3):
        for b in range(3):
            rot[a, b] = 1.0 if a == b else 0.0
    for i in range(n):
        t0, t1, t2 = trans0[i, 0], trans0[i, 1], trans0[i, 2]
        pos0 += rot[0, 0] * t0 + rot[0, 1] * t1 + rot[0, 2] * t2
        pos1 += rot[1, 0] * t0 + rot[1, 1] * t1 + rot[1, 2] * t2
        pos2 += rot[2, 0] * t0 + rot[2, 1] * t1 + rot[2, 2] * t2
        for a in range(3):
            r0, r1, r2 = rot[a, 0], rot[a, 1], rot[a, 2]
            for b in range(3):
                nxt[a, b] = r0 * rot0[i, 0, b] + r1 * rot0[i, 1, b] + r2 * rot0[i, 2, b]
        c = math.cos(q[i])
        s = math.sin(q[i])
        origins[i, 0] = pos0
        origins[i, 1] = pos1
        origins[i, 2] = pos2
        for a in range(3):
            axes[i, a] = nxt[a, 2]
            x = nxt[a, 0]
            y = nxt[a, 1]
            rot[a, 0] = c * x + s * y
            rot[a, 1] = c * y - s * x
            rot[a, 2] = nxt[a, 2]
    t0, t1, t2 = tip_trans[0], tip_trans[1], tip_trans[2]
    out_pos[0] = pos0 + rot[0, 0] * t0 + rot[0, 1] * t1 + rot[0, 2] * t2
    out_pos[1] = pos1 + rot[1, 0] * t0 + rot[1, 1] * t1 + rot[1, 2] * t2
    out_pos[2] = pos2 + rot[2, 0] * t0 + rot[2, 1] * t1 + rot[2, 2] * t2
    if want_rotation:
        for a in range(3):
            for b in range(3):
                out_rot[a, b] = (
                    rot[a, 0] * tip_rot[0, b]
                    + rot[a, 1] * tip_rot[1, b]
                    + rot[a, 2] * tip_rot[2, b]
                )
    if want_jacobian:
        for i in range(n):
            lx = out_pos[0] - origins[i, 0]
            ly = out_pos[1] - origins[i, 1]
            lz = out_pos[2] - origins[i, 2]
            zx, zy, zz = axes[i, 0], axes[i, 1], axes[i, 2]
            out_jac[0, i] = zy * lz - zz * ly
            out_jac[1, i] = zz * lx - zx * lz
            out_jac[2, i] = zx * ly - zy * lx
            if want_rotation:
                out_jac[3, i] = zx
                out_jac[4, i] = zy
                out_jac[5, i] = zz


@jit
def chain_kernel(
    start: int,
    stop: int,
    q: np.ndarray,
    rot0: np.ndarray,
    trans0: np.ndarray,
    tip_rot: np.ndarray,
    tip_trans: np.ndarray,
    want_jacobian: bool,
    want_rotation: bool,
    out_rot: np.ndarray,
    out_pos: np.ndarray,
    out_jac: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """Tip poses (N, 3, 3), positions (N, 3), Jacobians (N, 6, n) of rows ``start:stop``.

    See :class:`ftp.model.kinematics.SerialChain` for the recursion. ``out_rot``
    is only written when ``want_rotation`` (it may then be (1, 3, 3)).
    """
    n = q.shape[1]
    rot = np.empty((3, 3))
    nxt = np.empty((3, 3))
    origins = np.empty((n, 3))
    axes = np.empty((n, 3))
    for p in range(start, stop):
        chain_one(
            q[p],
            rot0,
            trans0,
            tip_rot,
            tip_trans,
            want_jacobian,
            want_rotation,
            rot,
            nxt,
            origins,
            axes,
            out_rot[p if want_rotation else 0],
            out_pos[p],
            out_jac[p],
        )
