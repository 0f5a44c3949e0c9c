"""Redundancy resolution: the damped-least-squares law of paper eq. (8).

.. math::

    \\dot\\theta = J^*\\,(\\dot p + \\alpha (p - x))
        + \\beta (I - J^* J)(\\theta_{ft} - \\theta),

with :math:`J^* = J^T (J J^T + \\lambda^2 I)^{-1}` the singularity-robust
inverse, whose damping grows as the smallest singular value
:math:`\\sigma_{min}` of :math:`J` falls below a threshold :math:`\\epsilon`:
:math:`\\lambda^2 = \\lambda_{max}^2 (1 - (\\sigma_{min}/\\epsilon)^2)`.
A locked joint has its Jacobian column zeroed and its null-space row removed,
so it never moves.

This one object is what the planner assumes happens after a failure and what
the executor runs, so the two cannot drift apart. The planner integrates it in
sub-steps of length ``dt`` with :math:`\\alpha = 1/dt`, which makes each
sub-step the Newton step :math:`\\theta \\leftarrow \\theta + J^*(p_{i+1} - x_i)`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["DampedLeastSquares", "smallest_singular_values"]


def smallest_singular_values(jacobians: np.ndarray) -> np.ndarray:
    """Smallest singular value of each (m, k) matrix in a batch (N, m, k), m <= k."""
    gram = jacobians @ np.transpose(jacobians, (0, 2, 1))
    eig = np.linalg.eigvalsh(gram)[:, 0]
    return np.sqrt(np.clip(eig, 0.0, None))


@dataclass(frozen=True)
class DampedLeastSquares:
    """Singularity-robust resolved-rate redundancy resolution (eq. 8).

    Attributes:
        damping: Largest damping :math:`\\lambda_{max}` [m].
        threshold: :math:`\\epsilon`, singular value below which damping starts
            [m/rad].
        gain: Task error gain :math:`\\alpha` [1/s].
        nullspace_gain: Gain :math:`\\beta` pulling toward the planned
            trajectory [1/s].
    """

    damping: float = 0.01
    threshold: float = 0.05
    gain: float = 50.0
    nullspace_gain: float = 5.0

    def inverse(self, jacobians: np.ndarray) -> np.ndarray:
        """Singularity-robust inverses (N, n, m) of task Jacobians (N, m, n)."""
        m = jacobians.shape[1]
        gram = jacobians @ np.transpose(jacobians, (0, 2, 1))
        sigma2 = np.clip(np.linalg.eigvalsh(gram)[:, 0], 0.0, None)
        eps2 = self.threshold**2
        lam2 = np.where(
            sigma2 < eps2, self.damping**2 * (1.0 - sigma2 / eps2), 0.0
        )
        damped = gram + lam2[:, None, None] * np.eye(m)
        # J^T (J J^T + lambda^2 I)^{-1}: solve instead of inverting.
        return np.transpose(
            np.linalg.solve(damped, jacobians), (0, 2, 1)
        )

    @staticmethod
    def lock(jacobians: np.ndarray, locked: np.ndarray | None) -> np.ndarray:
        """Zero the Jacobian columns of locked joints.

        Args:
            jacobians: Task Jacobians (N, m, n).
            locked: Boolean mask (N, n) or (n,) of locked joints, or ``None``.
        """
        if locked is None:
            return jacobians
        mask = np.broadcast_to(~np.asarray(locked, dtype=bool), (len(jacobians), jacobians.shape[2]))
        return jacobians * mask[:, None, :]

    def velocity(
        self,
        jacobians: np.ndarray,
        task_error: np.ndarray,
        task_velocity: np.ndarray | None = None,
        q: np.ndarray | None = None,
        q_reference: np.ndarray | None = None,
        locked: np.ndarray | None = None,
        gain: float | None = None,
    ) -> np.ndarray:
        """Joint velocities [rad/s] of eq. (8) for a batch.

        Args:
            jacobians: Task Jacobians (N, m, n).
            task_error: :math:`p - x`, (N, m).
            task_velocity: Feed-forward :math:`\\dot p`, (N, m) or (m,).
            q: Current postures (N, n), needed for the null-space term.
            q_reference: Planned postures :math:`\\theta_{ft}` (N, n).
            locked: Locked-joint mask (N, n) or (n,).
            gain: Overrides :attr:`gain` (the planner uses ``1/dt``).

        Returns:
            Joint velocities (N, n); exactly zero for locked joints.
        """
        alpha = self.gain if gain is None else gain
        jac = self.lock(jacobians, locked)
        inv = self.inverse(jac)
        command = alpha * task_error
        if task_velocity is not None:
            command = command + task_velocity
        qdot = np.einsum("nij,nj->ni", inv, command)
        if q is not None and q_reference is not None and self.nullspace_gain > 0:
            n = jac.shape[2]
            projector = np.eye(n) - inv @ jac
            diff = np.arctan2(np.sin(q_reference - q), np.cos(q_reference - q))
            qdot = qdot + self.nullspace_gain * np.einsum("nij,nj->ni", projector, diff)
        if locked is not None:
            qdot = np.where(np.broadcast_to(locked, qdot.shape), 0.0, qdot)
        return qdot
