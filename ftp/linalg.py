"""Batched small dense linear algebra for the hot loops.

The task Jacobians have ``m <= 6`` rows and ``n <= 7`` columns, so every
matrix here is tiny and the batch is large. The loops run compiled, one
matrix at a time (:mod:`ftp.kernels`), large batches split over threads.

For a Jacobian :math:`J` (m, n), ``m <= n``, with some columns zeroed by a
mask (locked joints), :math:`G = J J^T` and

- :func:`damped_least_squares` is :math:`J^T (G + \\lambda^2 I)^{-1} b`, the
  singularity-robust inverse applied to :math:`b`, with
  :math:`\\lambda^2 = c + \\lambda_{max}^2 (1 - \\sigma_{min}^2/\\epsilon^2)`
  when :math:`\\sigma_{min} < \\epsilon` (else :math:`c`), solved by Cholesky;
- :func:`smallest_singular_values` is :math:`\\sigma_{min}(J) =
  \\sqrt{\\lambda_{min}(G)}`, the eigenvalue by closed form for m <= 2 and
  Householder tridiagonalisation and implicit QL otherwise;
- :func:`reduced_smallest_singular_values` is :math:`\\sigma_{min}` of
  :math:`J` without column ``j``, for every ``j`` (the reduced arms), and
  :func:`reduced_above_floor` whether it exceeds a floor (a Cholesky test
  of :math:`G - \\text{floor}^2 I`, far cheaper than the eigenvalue).

``tests/test_kernels.py`` checks them against numpy's SVD and solver.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from . import kernels

__all__ = [
    "DampedSolution",
    "damped_least_squares",
    "DampedInverses",
    "damped_inverses",
    "smallest_singular_values",
    "reduced_smallest_singular_values",
    "reduced_above_floor",
]


class DampedSolution(NamedTuple):
    """Result of :func:`damped_least_squares`.

    Attributes:
        x: :math:`J^T (G + \\lambda^2 I)^{-1} b` (N, n), zero in masked columns.
        sigma: :math:`\\sigma_{min}` of the masked :math:`J` (N,) when
            requested; otherwise ``inf`` where it is above the threshold
            (not computed: no damping there), its value below, and zeros
            without a threshold.
    """

    x: np.ndarray
    sigma: np.ndarray


def _keep_mask(locked: np.ndarray | None, count: int, n: int) -> np.ndarray:
    """The kept-columns mask (N, n) from a locked mask (N, n), (n,) or ``None``."""
    if locked is None:
        return np.ones((count, n), dtype=np.bool_)
    return np.ascontiguousarray(~np.broadcast_to(np.asarray(locked, dtype=bool), (count, n)))


def _batch(jacobians: np.ndarray) -> np.ndarray:
    """A C-contiguous float64 batch (N, m, n)."""
    jac = np.ascontiguousarray(jacobians, dtype=np.float64)
    if jac.ndim != 3:
        raise ValueError(f"expected a batch of matrices (N, m, n), got shape {jac.shape}")
    return jac


def damped_least_squares(
    jacobians: np.ndarray,
    rhs: np.ndarray,
    locked: np.ndarray | None = None,
    damping: float = 0.0,
    threshold: float = 0.0,
    constant: float = 0.0,
    sigma: bool = False,
) -> DampedSolution:
    """:math:`J^T (J J^T + \\lambda^2 I)^{-1} b` for a batch, locked columns zeroed.

    Args:
        jacobians: Matrices (N, m, n), ``m <= n``.
        rhs: Right-hand sides :math:`b` (N, m).
        locked: Columns to zero, (N, n) or (n,) booleans, or ``None``.
        damping: :math:`\\lambda_{max}` (reached at :math:`\\sigma_{min} = 0`).
        threshold: :math:`\\epsilon`, the singular value below which the
            damping starts (0: never).
        constant: :math:`c`, damping :math:`\\lambda^2` always added.
        sigma: Whether to return :math:`\\sigma_{min}` for every row (see
            :class:`DampedSolution` otherwise).

    Returns:
        The :class:`DampedSolution` ``(x (N, n), sigma (N,))``.
    """
    jac = _batch(jacobians)
    count, m, n = jac.shape
    b = np.ascontiguousarray(np.broadcast_to(rhs, (count, m)), dtype=np.float64)
    keep = _keep_mask(locked, count, n)
    x = np.empty((count, n))
    sig = np.zeros(count)
    kernels.run_rows(
        kernels.dls_kernel,
        count,
        jac,
        b,
        keep,
        float(damping) ** 2,
        float(threshold) ** 2,
        float(constant),
        bool(sigma),
        x,
        sig,
    )
    return DampedSolution(x, sig)


class DampedInverses(NamedTuple):
    """Result of :func:`damped_inverses`.

    Attributes:
        inverse: :math:`J^* = J^T (J J^T + \\lambda^2 I)^{-1}` (N, n, m).
        sigma: :math:`\\sigma_{min}(J)` (N,).
    """

    inverse: np.ndarray
    sigma: np.ndarray


def damped_inverses(
    jacobians: np.ndarray, damping: float = 0.0, threshold: float = 0.0, constant: float = 0.0
) -> DampedInverses:
    """The singularity-robust inverses :math:`J^*` (N, n, m) of a batch (N, m, n), m <= n.

    Column ``a`` is :func:`damped_least_squares` of :math:`e_a` with
    ``sigma=True``, bit for bit, from one Gram matrix, eigenvalue and
    Cholesky factor per matrix instead of m (the same operations).

    Args:
        jacobians: Matrices (N, m, n).
        damping: :math:`\\lambda_{max}`.
        threshold: :math:`\\epsilon` (0: never damped).
        constant: :math:`c`, damping :math:`\\lambda^2` always added.
    """
    jac = _batch(jacobians)
    count, m, n = jac.shape
    inverse = np.empty((count, n, m))
    sigma = np.empty(count)
    kernels.run_rows(
        kernels.dls_inverse_kernel,
        count,
        jac,
        float(damping) ** 2,
        float(threshold) ** 2,
        float(constant),
        inverse,
        sigma,
    )
    return DampedInverses(inverse, sigma)


def smallest_singular_values(jacobians: np.ndarray, locked: np.ndarray | None = None) -> np.ndarray:
    """:math:`\\sigma_{min}` of each (m, n) matrix of a batch (N, m, n), m <= n.

    Args:
        jacobians: The matrices.
        locked: Columns to leave out, (N, n) or (n,) booleans, or ``None``.
    """
    jac = _batch(jacobians)
    count, _, n = jac.shape
    out = np.empty(count)
    kernels.run_rows(kernels.gram_sigma_kernel, count, jac, _keep_mask(locked, count, n), out)
    return out


def reduced_smallest_singular_values(jacobians: np.ndarray) -> np.ndarray:
    """:math:`\\sigma_{min}` of each matrix with column ``j`` removed, (n, N).

    Row ``j`` is the reduced arm's for a failure of joint ``j``; needs
    ``m <= n - 1``.
    """
    jac = _batch(jacobians)
    count, _, n = jac.shape
    out = np.empty((n, count))
    kernels.run_rows(kernels.reduced_sigma_kernel, count, jac, out)
    return out


def reduced_above_floor(jacobians: np.ndarray, floor: float) -> np.ndarray:
    """Whether :math:`\\sigma_{min} >` ``floor`` with column ``j`` removed, (n, N).

    :func:`reduced_smallest_singular_values` compared with the floor, by a
    Cholesky test of :math:`G_{\\bar j} - \\text{floor}^2 I` (positive
    definite exactly when the reduced arm's :math:`\\sigma_{min}` is above
    the floor), without the eigenvalues.
    """
    jac = _batch(jacobians)
    count, _, n = jac.shape
    out = np.empty((n, count), dtype=np.bool_)
    kernels.run_rows(kernels.reduced_above_kernel, count, jac, float(floor) ** 2, out)
    return out
