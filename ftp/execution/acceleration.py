"""Joint acceleration limits: the executor's accelerations against them, and the step at a lock.

The executor holds a velocity over each control period
(:math:`\\theta_{k+1} = \\theta_k + T_k \\dot\\theta_k`, :math:`T_k = t_{k+1} - t_k`),
so its velocities are the chords of its record
(:func:`~ftp.execution.velocity.chord_velocities`) and the acceleration it
commands at tick k is the change of the held velocity there, spread over the
period about the tick:

.. math::

    \\ddot\\theta_k = \\frac{\\dot\\theta_k - \\dot\\theta_{k-1}}{(T_{k-1} + T_k) / 2},
    \\qquad k = 1, \\dots, K - 2

(:func:`held_accelerations`; with equal periods T,
:math:`(\\theta_{k+1} - 2\\theta_k + \\theta_{k-1}) / T^2`, the second central
difference). A run keeps the limits when :math:`|\\ddot\\theta_{k j}| \\le a_j`
at every such tick and joint (:func:`acceleration_ratios`:
:math:`|\\ddot\\theta_{k j}| / a_j`, 0 for a joint without a limit,
:math:`a_j = \\infty`). The first and last ticks have none: the run starts
at its first held velocity and ends at its last (the path moves from t = 0
to its end), as the velocity limits assume.

A failure is not a bounded acceleration: at the tick :math:`k^*` at which a
joint locks it stops and the others' velocities jump to the locked arm's.
That tick's change :math:`\\dot\\theta_{k^*} - \\dot\\theta_{k^*-1}` is a
*step* [rad/s] (:func:`lock_steps`), reported on its own
(:attr:`AccelerationMaxima.step_at_lock`) and not checked against the
limits; every other tick of a failure run is (a tick at which a joint frees
again is a step too).

A planned trajectory at the path's instants :math:`t_k = k T / (P - 1)`,
scaled uniformly in time (:math:`t = s T`), has chord velocities
:math:`\\propto 1/T` and second differences :math:`\\propto 1/T^2`: with
:math:`\\ddot\\theta_{k j}` its second differences at the task's duration
T, the shortest duration the acceleration limits allow is

.. math::

    T_a = T \\sqrt{\\max_{k, j} |\\ddot\\theta_{k j}| / a_j}

(:func:`shortest_duration_acceleration`), and with the velocity limits'
:math:`T_v` (:func:`~ftp.execution.velocity.shortest_duration`) the shortest
duration is :math:`\\max(T_v, T_a)`. The executor follows the planned
postures linearly between them and feeds their chord velocity forward, so it
changes its null-space velocity at each planned posture within one or two
control periods instead of over a planner step: its accelerations exceed the
trajectory's second differences there, and certification checks what the
executor ran.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..angles import wrap
from .control import Execution
from .limits import limits_in_degrees, over_limit_detail, ratio_summary
from .maxima import RunMaxima, run_maxima

__all__ = [
    "AccelerationMaxima",
    "held_accelerations",
    "acceleration_ratios",
    "step_ticks",
    "lock_steps",
    "shortest_duration_acceleration",
    "acceleration_detail",
]


def held_accelerations(times: np.ndarray, postures: np.ndarray) -> np.ndarray:
    """Accelerations at the inner ticks, (..., K - 2, n) [rad/s^2] (row i is tick i + 1).

    :math:`(\\dot\\theta_k - \\dot\\theta_{k-1}) / ((T_{k-1} + T_k) / 2)` of the
    held velocities (the chords, angle differences wrapped to
    :math:`(-\\pi, \\pi]`).

    Args:
        times: Instants (K,) [s], increasing.
        postures: Postures (..., K, n) [rad].
    """
    times = np.asarray(times, dtype=float)
    delta = wrap(np.diff(np.asarray(postures, dtype=float), axis=-2))
    velocities = delta / np.diff(times)[:, None]  # (..., K - 1, n): the chords
    between = 0.5 * (times[2:] - times[:-2])  # (K - 2,)
    return np.asarray(np.diff(velocities, axis=-2) / between[:, None])


def acceleration_ratios(times: np.ndarray, postures: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """:math:`|\\ddot\\theta| / a` at the inner ticks (..., K - 2, n); 0 where there is no limit.

    Args:
        times: Instants (K,) [s].
        postures: Postures (..., K, n) [rad].
        limit: Acceleration limits (n,) [rad/s^2], ``inf`` for none.
    """
    return np.abs(held_accelerations(times, postures)) / np.asarray(limit, dtype=float)


def step_ticks(locked: np.ndarray) -> np.ndarray:
    """The inner ticks at which a run's locked joints change (..., K - 2): a lock or a release.

    Args:
        locked: Locked-joint masks (..., K, n) (:attr:`~ftp.execution.control.Execution.locked`).
    """
    locked = np.asarray(locked, dtype=bool)
    changed = np.any(locked[..., 1:, :] != locked[..., :-1, :], axis=-1)  # (..., K - 1)
    return np.asarray(changed[..., :-1])  # tick k changed from k - 1, for k = 1 .. K - 2


def lock_steps(times: np.ndarray, postures: np.ndarray, locked: np.ndarray) -> np.ndarray:
    """The velocity step at each run's lock (..., n) [rad/s].

    :math:`|\\dot\\theta_{k^*} - \\dot\\theta_{k^*-1}|`, the change of the held
    velocity at the lock's tick :math:`k^*`.

    :math:`k^*` is the first tick with a joint locked; 0 for a run without
    one, or whose lock comes at the first or last tick (no velocity on one side).

    Args:
        times: Instants (K,) [s].
        postures: Postures (..., K, n) [rad].
        locked: Locked-joint masks (..., K, n).
    """
    times = np.asarray(times, dtype=float)
    delta = wrap(np.diff(np.asarray(postures, dtype=float), axis=-2))
    change = np.abs(
        np.diff(delta / np.diff(times)[:, None], axis=-2)
    )  # (..., K - 2, n): tick i + 1
    any_locked = np.any(np.asarray(locked, dtype=bool), axis=-1)  # (..., K)
    first = np.argmax(any_locked, axis=-1)  # (...)
    inner = any_locked.any(axis=-1) & (first >= 1) & (first <= change.shape[-2])
    row = np.clip(first - 1, 0, max(change.shape[-2] - 1, 0))
    if change.shape[-2] == 0:
        return np.zeros((*any_locked.shape[:-1], np.shape(postures)[-1]))
    picked = np.take_along_axis(change, row[..., None, None], axis=-2)[..., 0, :]
    return np.where(inner[..., None], picked, 0.0)


def shortest_duration_acceleration(
    times: np.ndarray, trajectory: np.ndarray, limit: np.ndarray
) -> float:
    """The shortest duration the acceleration limits allow a trajectory [s]: :math:`T_a`.

    :math:`T \\sqrt{\\max_{k j} |\\ddot\\theta_{k j}| / a_j}` with
    :math:`\\ddot\\theta` the trajectory's second differences at its
    instants (0 when no joint has a limit, or there are fewer than 3 samples).

    Args:
        times: The trajectory's instants (P,) [s], from 0 to the duration T.
        trajectory: Postures (P, n) [rad].
        limit: Acceleration limits (n,) [rad/s^2], ``inf`` for none.
    """
    times = np.asarray(times, dtype=float)
    ratios = acceleration_ratios(times, trajectory, limit)
    return float((times[-1] - times[0]) * np.sqrt(ratios.max(initial=0.0)))


def acceleration_detail(
    ratios: np.ndarray, accelerations: np.ndarray, joint_names: Sequence[str]
) -> str:
    """The joints over their acceleration limits at one tick, by name, with the ratio.

    E.g. ``"elbow |theta_ddot| 95.1 deg/s^2 = 1.06 x its limit"``.

    Args:
        ratios: :math:`|\\ddot\\theta_j| / a_j` (n,).
        accelerations: :math:`\\ddot\\theta_j` (n,) [rad/s^2].
        joint_names: The joints' names (n,).
    """
    return over_limit_detail(
        ratios, accelerations, joint_names, "theta_ddot", "deg/s^2", "acceleration"
    )


@dataclass(frozen=True)
class AccelerationMaxima:
    """The largest :math:`|\\ddot\\theta_j| / a_j` of a verification, per joint, and the lock steps.

    Attributes:
        limit: Acceleration limits (n,) [rad/s^2], ``inf`` for none.
        nominal: Over the run without failure (n,).
        after_failure: Over every failure run, the ticks after its lock (n,)
            (the lock's tick excluded: :attr:`step_at_lock`); 0 without failure runs.
        step_at_lock: The largest velocity step at a lock over the failure
            runs, :math:`|\\dot\\theta_{k^*} - \\dot\\theta_{k^*-1}|` (n,) [rad/s]
            (not checked against a limit).
    """

    limit: np.ndarray
    nominal: np.ndarray
    after_failure: np.ndarray
    step_at_lock: np.ndarray

    @classmethod
    def of(
        cls,
        run: Execution,
        limit: np.ndarray,
        nominal_row: int = 0,
        maxima: RunMaxima | None = None,
    ) -> AccelerationMaxima:
        """The maxima of a batch ``run`` whose row ``nominal_row`` has no failure.

        Args:
            run: The executor's record (B, T, n).
            limit: Acceleration limits (n,) [rad/s^2], ``inf`` for none.
            nominal_row: The run without failure.
            maxima: :func:`~ftp.execution.maxima.run_maxima` of ``run`` with
                these acceleration limits (and ``nominal_row``) when already computed.
        """
        limit = np.asarray(limit, dtype=float)
        if maxima is None or maxima.acceleration is None or maxima.step_at_lock is None:
            maxima = run_maxima(run, np.full(len(limit), np.inf), limit, nominal_row)
        assert maxima.acceleration is not None and maxima.step_at_lock is not None
        others = np.delete(maxima.acceleration, nominal_row, axis=0)
        steps = np.delete(maxima.step_at_lock, nominal_row, axis=0)
        return cls(
            limit,
            maxima.acceleration[nominal_row],
            others.max(axis=0, initial=0.0),
            steps.max(axis=0, initial=0.0),
        )

    def summary(self, joint_names: Sequence[str]) -> dict[str, Any]:
        """``verify.json``'s ``"acceleration"``: limits [deg/s^2], ratios, lock steps."""
        return {
            "limits_deg_s2": limits_in_degrees(self.limit, joint_names),
            "ratio": "|theta_ddot| / limit, the change of the held velocity at each control tick "
            "over the period about it; the lock's tick excluded",
            "nominal": ratio_summary(self.nominal, joint_names),
            "after_failure": ratio_summary(self.after_failure, joint_names),
            "step_at_lock_rad_s": {
                name: round(float(s), 6)
                for name, s in zip(joint_names, self.step_at_lock, strict=True)
            },
        }
