"""Shared integrator of the baselines: eq. (8)'s task term plus a null-space drive."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..control import JointReference
from ..preimage import KinematicMap
from ..resolution import DampedLeastSquares
from ..task import Task

__all__ = ["follow_path"]

NullDrive = Callable[[np.ndarray], np.ndarray]


def follow_path(
    task: Task,
    start: np.ndarray,
    drive: NullDrive | None = None,
    gain: float = 1.0,
) -> np.ndarray:
    """Follow the task's path from ``start`` at the controller's rate.

    :math:`\\dot\\theta = J^*(\\dot p + \\alpha (p - x)) + k (I - J^* J)\\, z(\\theta)`
    with the task's damped law and :math:`z` = ``drive`` (none: least norm).

    Returns:
        Postures (P, n) [rad] at the task's steps.
    """
    robot = task.build_robot()
    kmap = KinematicMap(robot.chain, robot.space)
    law = DampedLeastSquares.from_settings(task.settings, task.controller)
    controller = task.controller
    period = 1.0 / controller.rate_hz
    ticks = np.arange(0.0, task.duration + 1e-12, period)
    q = np.asarray(start, dtype=float)[None, :].copy()
    record = np.empty((len(ticks), robot.n))
    eye = np.eye(robot.n)
    for i, t in enumerate(ticks):
        record[i] = q[0]
        err, jac = kmap.error_and_jacobian(q, task.path.position(t))
        chord = np.zeros((1, robot.m))
        step = np.asarray(task.path.position(t + period) - task.path.position(t))
        chord[0, : len(step)] = step / period
        qdot, _ = law.apply_inverse(jac, chord + law.gain * err)
        if drive is not None:
            projector = eye - law.inverse(jac)[0] @ jac[0]
            qdot = qdot + gain * (projector @ drive(q[0]))[None, :]
        q = q + period * qdot
    times = task.times()
    return JointReference(ticks, record).at(times)
