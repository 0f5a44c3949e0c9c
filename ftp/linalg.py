"""Batched small dense linear algebra for the hot loops.

The task Jacobians have ``m <= 6`` rows, so the Gram matrices
:math:`G = J J^T` are tiny. numpy's batched ``eigvalsh`` and ``solve`` carry a
large per-matrix overhead for them; for ``m <= 2`` these functions use closed
forms and fall back to numpy otherwise.
"""

from __future__ import annotations

import numpy as np

__all__ = ["gram", "min_eigenvalue", "solve_spd"]


def gram(jacobians: np.ndarray) -> np.ndarray:
    """:math:`J J^T` for a batch (N, m, n) -> (N, m, m)."""
    return jacobians @ np.transpose(jacobians, (0, 2, 1))


def min_eigenvalue(g: np.ndarray) -> np.ndarray:
    """Smallest eigenvalue of each symmetric (m, m) matrix of a batch -> (N,)."""
    m = g.shape[1]
    if m == 1:
        return g[:, 0, 0].copy()
    if m == 2:
        a, b, c = g[:, 0, 0], g[:, 0, 1], g[:, 1, 1]
        half = 0.5 * (a - c)
        return 0.5 * (a + c) - np.sqrt(half * half + b * b)
    return np.linalg.eigvalsh(g)[:, 0]


def solve_spd(g: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Solve :math:`G x = b` for a batch of small SPD matrices.

    Args:
        g: Matrices (N, m, m).
        rhs: Right-hand sides (N, m).

    Returns:
        Solutions (N, m).
    """
    m = g.shape[1]
    if m == 1:
        return rhs / g[:, 0, :]
    if m == 2:
        a, b, c = g[:, 0, 0], g[:, 0, 1], g[:, 1, 1]
        det = a * c - b * b
        x0 = (c * rhs[:, 0] - b * rhs[:, 1]) / det
        x1 = (a * rhs[:, 1] - b * rhs[:, 0]) / det
        return np.stack([x0, x1], axis=1)
    return np.linalg.solve(g, rhs[..., None])[..., 0]
