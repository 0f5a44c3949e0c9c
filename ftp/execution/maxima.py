"""The largest velocity and acceleration ratios of each run of a record, in one pass.

:class:`~ftp.execution.velocity.VelocityMaxima` and
:class:`~ftp.execution.acceleration.AccelerationMaxima` summarise a
verification's record by the largest :math:`|\\dot\\theta_{k j}| / v_j` and
:math:`|\\ddot\\theta_{k j}| / a_j` per joint, over the nominal run and over
the failure runs after their lock; :func:`run_maxima` computes both per run
in one compiled pass over the record
(:func:`ftp.kernels.records.motion_maxima_kernel`, threaded over the runs),
as :func:`~ftp.execution.velocity.velocity_ratios`,
:func:`~ftp.execution.acceleration.acceleration_ratios` and
:func:`~ftp.execution.acceleration.lock_steps` compute them, bit for bit
(``tests/test_records.py``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..kernels import run_rows
from ..kernels.records import motion_maxima_kernel
from .control import Execution

__all__ = ["RunMaxima", "run_maxima"]


class RunMaxima(NamedTuple):
    """Per run and joint (B, n): the largest ratios, and the velocity step at the lock.

    Attributes:
        velocity: :math:`\\max_k |\\dot\\theta_{k j}| / v_j` over every period
            of the nominal run, over the periods with a joint locked at their
            start of the others; 0 over none, NaN when a NaN is among them.
        acceleration: :math:`\\max_k |\\ddot\\theta_{k j}| / a_j` over every
            inner tick of the nominal run, over those of the others with a
            joint locked and the same locked joints as the tick before; ``None``
            when not computed.
        step_at_lock: :math:`|\\dot\\theta_{k^* j} - \\dot\\theta_{k^*-1, j}|`
            [rad/s] at each run's first locked tick :math:`k^*` (0 when it is
            the first or the last tick, or there is none); ``None`` when not computed.
    """

    velocity: np.ndarray
    acceleration: np.ndarray | None
    step_at_lock: np.ndarray | None


def run_maxima(
    run: Execution,
    velocity_limit: np.ndarray,
    acceleration_limit: np.ndarray | None = None,
    nominal_row: int = 0,
) -> RunMaxima:
    """The ratios' maxima of every run of ``run``, whose row ``nominal_row`` has no failure.

    Args:
        run: The executor's record (B, T, n).
        velocity_limit: Velocity limits (n,) [rad/s], ``inf`` for none.
        acceleration_limit: Acceleration limits (n,) [rad/s^2], ``inf`` for
            none; ``None``: the accelerations are not computed.
        nominal_row: The run every period and tick of which counts.
    """
    postures = np.ascontiguousarray(run.postures, dtype=float)
    batch, _, n = postures.shape
    every = np.zeros(batch, dtype=bool)
    every[nominal_row] = True
    accelerations = acceleration_limit is not None
    velocity = np.empty((batch, n))
    acceleration = np.zeros((batch, n))
    steps = np.zeros((batch, n))
    run_rows(
        motion_maxima_kernel,
        batch,
        np.ascontiguousarray(run.times, dtype=float),
        postures,
        np.ascontiguousarray(run.locked, dtype=bool),
        every,
        _per_joint(velocity_limit, n),
        _per_joint(np.inf if acceleration_limit is None else acceleration_limit, n),
        accelerations,
        velocity,
        acceleration,
        steps,
    )
    if not accelerations:
        return RunMaxima(velocity, None, None)
    return RunMaxima(velocity, acceleration, steps)


def _per_joint(limit: np.ndarray | float, n: int) -> np.ndarray:
    """Limits as a contiguous float array (n,) (a scalar or (1,) broadcast, as numpy would)."""
    return np.ascontiguousarray(np.broadcast_to(np.asarray(limit, dtype=float), (n,)))
