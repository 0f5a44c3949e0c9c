"""The eq. (8) executor as a controller a user calls from their own loop.

:class:`Controller` evaluates, for one posture :math:`\\theta` at time t,

.. math::

    \\dot\\theta = J^*(\\dot p + \\alpha (p(t) - x(\\theta)))
        + (I - J^* J)\\,(\\dot\\theta_{ft} + \\beta\\,
        \\operatorname{wrap}(\\theta_{ft}(t) - \\theta)),

with the locked joints' Jacobian columns zeroed, their velocities zero and the
null-space term off while a joint is locked: the very arithmetic of one tick
of :class:`~ftp.execution.control.Executor`'s numpy loop (it calls the
executor's own methods), so that stepping it in a plain loop,
:math:`\\theta_{k+1} = \\theta_k + T\\,\\dot\\theta_k`, reproduces that
loop's run bit for bit (``Executor(..., compiled=False)``), and the
executor's compiled run (what ``ftp verify`` and :meth:`ftp.Plan.recovery`
give) to rounding, within 1e-12 rad (``tests/test_recovery.py``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..exceptions import ShapeError
from ..model.robot import Robot
from ..path import CartesianPath
from ..settings import ControllerSettings, PlannerSettings
from .control import Executor, JointReference, resolve_joint
from .resolution import DampedLeastSquares

__all__ = ["Controller"]


class Controller:
    """Eq. (8) along a planned trajectory, one call per control tick.

    Args:
        robot: The arm.
        path: The Cartesian path :math:`p(t)`.
        reference: The planned trajectory :math:`\\theta_{ft}(t)`.
        resolution: The redundancy-resolution law.
        rate_hz: Control rate [Hz]: the default period of :meth:`step`.
    """

    def __init__(
        self,
        robot: Robot,
        path: CartesianPath,
        reference: JointReference,
        resolution: DampedLeastSquares,
        rate_hz: float,
    ) -> None:
        self.executor = Executor(robot, path, resolution, rate_hz, check_collisions=False)
        self.reference = reference

    @classmethod
    def of(
        cls,
        robot: Robot,
        path: CartesianPath,
        times: np.ndarray,
        trajectory: np.ndarray,
        settings: PlannerSettings,
        controller: ControllerSettings,
    ) -> Controller:
        """The controller ``ftp verify`` runs for a planned trajectory.

        Args:
            robot: The arm.
            path: The Cartesian path.
            times: Step times (P,) [s].
            trajectory: Planned postures (P, n) [rad].
            settings: The planner's settings (damping, singularity margin).
            controller: The executor's settings (rate, gains).
        """
        law = DampedLeastSquares.from_settings(settings, controller)
        return cls(robot, path, JointReference(times, trajectory), law, controller.rate_hz)

    @property
    def rate_hz(self) -> float:
        """Control rate [Hz]."""
        return self.executor.rate_hz

    @property
    def joint_names(self) -> list[str]:
        """The joints' URDF names, in model order."""
        return list(self.executor.robot.joint_names)

    def locked_mask(self, locked: Sequence[int | str] | np.ndarray | None) -> np.ndarray:
        """A locked-joint mask (n,) from joints by index or name, or a mask.

        Raises:
            FtpError: If a joint is unknown (see
                :func:`~ftp.execution.control.resolve_joint`).
            ShapeError: If a boolean mask has not n entries.
        """
        n = self.executor.robot.n
        mask = np.zeros(n, dtype=bool)
        if locked is None:
            return mask
        values = np.asarray(locked)
        if values.dtype == bool:
            if values.shape != (n,):
                raise ShapeError("locked", f"({n},)", values.shape)
            return values.copy()
        for joint in list(locked):
            index = joint if isinstance(joint, str) else int(joint)
            mask[resolve_joint(index, self.joint_names)] = True
        return mask

    def step(
        self,
        theta: np.ndarray,
        t: float,
        locked: Sequence[int | str] | np.ndarray | None = None,
        period: float | None = None,
    ) -> np.ndarray:
        """Joint velocities :math:`\\dot\\theta` (n,) [rad/s] to hold over the coming period.

        Args:
            theta: The measured posture (n,) [rad].
            t: Time along the path [s].
            locked: The locked joints (indices from 0 or URDF names, or a
                boolean mask (n,)); none by default.
            period: The coming control period [s] (the chord velocities
                :math:`\\dot p` and :math:`\\dot\\theta_{ft}` are taken over
                it); ``1 / rate_hz`` by default.

        Returns:
            :math:`\\dot\\theta` (n,) [rad/s]; exactly 0 for a locked joint.

        Raises:
            ShapeError: If ``theta`` is not (n,).
        """
        executor = self.executor
        n = executor.robot.n
        q = np.asarray(theta, dtype=float)
        if q.shape != (n,):
            raise ShapeError("theta", f"({n},)", q.shape)
        mask = self.locked_mask(locked)[None, :]
        period = executor.period if period is None else float(period)
        q_live = q[None, :]
        err, jac = executor.kmap.error_and_jacobian(q_live, executor.path.position(t))
        law = executor.resolution
        locked_jac = law.lock(jac, mask)
        qdot = law.velocity(
            jac, err, task_velocity=executor.task_velocity(float(t), period), locked=mask
        )
        qdot = qdot + executor.nullspace_term(
            locked_jac, q_live, mask, float(t), period, self.reference, None
        )
        return np.asarray(qdot[0])
