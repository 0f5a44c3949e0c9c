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

from ..linalg import damped_inverses, damped_least_squares, smallest_singular_values
from ..settings import ControllerSettings, PlannerSettings

__all__ = ["DampedLeastSquares", "smallest_singular_values"]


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

    @classmethod
    def from_settings(
        cls, planner: PlannerSettings, controller: ControllerSettings | None = None
    ) -> DampedLeastSquares:
        """The law a task's settings describe.

        The planner's damping and singularity threshold (twice its margin
        ``sigma_min``), the controller's gains.
        """
        controller = controller or ControllerSettings()
        return cls(
            damping=planner.damping,
            threshold=2.0 * planner.sigma_min,
            gain=controller.gain,
            nullspace_gain=controller.nullspace_gain,
        )

    def apply_inverse(
        self, jacobians: np.ndarray, command: np.ndarray, locked: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """:math:`J^* c` for a batch, and :math:`\\sigma_{min}(J)`.

        Args:
            jacobians: Task Jacobians (N, m, n).
            command: Task-space commands (N, m).
            locked: Locked-joint mask (N, n) or (n,) whose columns count as
                zero, or ``None``.

        Returns:
            ``(J^* c (N, n), smallest singular values (N,))``.
        """
        solution = damped_least_squares(
            jacobians, command, locked, self.damping, self.threshold, sigma=True
        )
        return solution.x, solution.sigma

    def inverse(self, jacobians: np.ndarray) -> np.ndarray:
        """Singularity-robust inverses (N, n, m) of task Jacobians (N, m, n).

        Column ``a`` of :math:`J^*` is :math:`J^* e_a`, :meth:`apply_inverse`
        of :math:`e_a` bit for bit (:func:`~ftp.linalg.damped_inverses`).
        """
        return damped_inverses(jacobians, self.damping, self.threshold).inverse

    @staticmethod
    def lock(jacobians: np.ndarray, locked: np.ndarray | None) -> np.ndarray:
        """Zero the Jacobian columns of locked joints.

        Args:
            jacobians: Task Jacobians (N, m, n).
            locked: Boolean mask (N, n) or (n,) of locked joints, or ``None``.
        """
        if locked is None:
            return jacobians
        keep = ~np.broadcast_to(
            np.asarray(locked, dtype=bool), (len(jacobians), jacobians.shape[2])
        )
        return jacobians * keep[:, None, :]

    def step(
        self,
        jacobians: np.ndarray,
        task_error: np.ndarray,
        locked: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """One discrete step :math:`\\Delta\\theta = J^* e` (gain 1, no null space).

        This is :meth:`velocity` integrated over one sub-step ``dt`` with
        :math:`\\alpha = 1/dt` and no null-space term, the form the planner
        uses to trace alternate trajectories (after a failure the executor
        drops the null-space term too).

        Returns:
            ``(joint steps (N, n) [rad], sigma_min of the locked Jacobian (N,))``.
        """
        return self.apply_inverse(jacobians, task_error, locked)

    def _nullspace(self, jac: np.ndarray, q: np.ndarray, q_reference: np.ndarray) -> np.ndarray:
        """:math:`\\beta (I - J^* J)(\\theta_{ref} - \\theta)` for a batch (N, n)."""
        n = jac.shape[2]
        projector = np.eye(n) - self.inverse(jac) @ jac
        diff = np.arctan2(np.sin(q_reference - q), np.cos(q_reference - q))
        return np.asarray(self.nullspace_gain * np.einsum("nij,nj->ni", projector, diff))

    def velocity(
        self,
        jacobians: np.ndarray,
        task_error: np.ndarray,
        task_velocity: np.ndarray | None = None,
        q: np.ndarray | None = None,
        q_reference: np.ndarray | None = None,
        locked: np.ndarray | None = None,
    ) -> np.ndarray:
        """Joint velocities [rad/s] of eq. (8) for a batch.

        Args:
            jacobians: Task Jacobians (N, m, n).
            task_error: :math:`p - x`, (N, m).
            task_velocity: Feed-forward :math:`\\dot p`, (N, m) or (m,).
            q: Current postures (N, n), needed for the null-space term.
            q_reference: Planned postures :math:`\\theta_{ft}` (N, n).
            locked: Locked-joint mask (N, n) or (n,).

        Returns:
            Joint velocities (N, n); exactly zero for locked joints.
        """
        jac = self.lock(jacobians, locked)
        command = self.gain * task_error
        if task_velocity is not None:
            command = command + task_velocity
        qdot, _ = self.apply_inverse(jac, command)
        if q is not None and q_reference is not None and self.nullspace_gain > 0:
            qdot = qdot + self._nullspace(jac, q, np.broadcast_to(q_reference, q.shape))
        if locked is not None:
            qdot = np.where(np.broadcast_to(locked, qdot.shape), 0.0, qdot)
        return qdot
