"""The rotation log map :math:`\\log(R)^\\vee` (a rotation vector), compiled.

``tests/test_kernels.py`` checks it against scipy's ``Rotation.as_rotvec``.
"""

from __future__ import annotations

import math

import numpy as np

from .jit import inline, jit

__all__ = ["rotvec_one", "rotvec_kernel"]


@inline
def rotvec_one(rel: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover - compiled
    """Rotation vector :math:`\\log(R)^\\vee` (3,) of one rotation ``rel`` (3, 3).

    The unit quaternion by Shepperd's method (the largest of the four
    candidates, as scipy does), made to have ``w >= 0``, then
    :math:`\\phi = \\vartheta\\, v / \\sin(\\vartheta / 2)` with
    :math:`\\vartheta = 2\\,\\operatorname{atan2}(|v|, w)`, by its series
    :math:`2 + \\vartheta^2/12 + 7\\vartheta^4/2880` for
    :math:`\\vartheta \\le 10^{-3}` (scipy's ``Rotation.as_rotvec``).
    """
    m00, m01, m02 = rel[0, 0], rel[0, 1], rel[0, 2]
    m10, m11, m12 = rel[1, 0], rel[1, 1], rel[1, 2]
    m20, m21, m22 = rel[2, 0], rel[2, 1], rel[2, 2]
    trace = m00 + m11 + m22
    best = 0  # argmax of (m00, m11, m22, trace), first on ties as scipy's
    value = m00
    if m11 > value:
        best, value = 1, m11
    if m22 > value:
        best, value = 2, m22
    if trace > value:
        best, value = 3, trace
    if best == 3:
        x = m21 - m12
        y = m02 - m20
        z = m10 - m01
        w = 1.0 + trace
    elif best == 0:
        x = 1.0 + m00 - m11 - m22
        y = m01 + m10
        z = m02 + m20
        w = m21 - m12
    elif best == 1:
        x = m01 + m10
        y = 1.0 - m00 + m11 - m22
        z = m12 + m21
        w = m02 - m20
    else:
        x = m02 + m20
        y = m12 + m21
        z = 1.0 - m00 - m11 + m22
        w = m10 - m01
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / norm, y / norm, z / norm, w / norm
    if w < 0.0:
        x, y, z, w = -x, -y, -z, -w
    vnorm = math.sqrt(x * x + y * y + z * z)
    angle = 2.0 * math.atan2(vnorm, w)
    if angle <= 1e-3:
        a2 = angle * angle
        scale = 2.0 + a2 / 12.0 + 7.0 * a2 * a2 / 2880.0
    else:
        scale = angle / math.sin(angle / 2.0)
    out[0] = scale * x
    out[1] = scale * y
    out[2] = scale * z


@jit
def rotvec_kernel(
    start: int, stop: int, rel: np.ndarray, out: np.ndarray
) -> None:  # pragma: no cover - compiled
    """Rotation vectors (N, 3) of rows ``start:stop`` of ``rel`` (N, 3, 3) (:func:`rotvec_one`)."""
    for p in range(start, stop):
        rotvec_one(rel[p], out[p])
