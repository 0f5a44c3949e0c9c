"""Joint velocity limits: the executor's velocities against them, and the shortest duration.

The executor holds each joint velocity for one control period
(:math:`\\theta_{k+1} = \\theta_k + T_k \\dot\\theta_k`), so the velocities it
commanded are exactly the chords of its record,

.. math::

    \\dot\\theta_k = (\\theta_{k+1} - \\theta_k) / (t_{k+1} - t_k),

and a run keeps the limits when :math:`|\\dot\\theta_{k j}| \\le v_j` for every
period k and joint j (:func:`velocity_ratios`: :math:`|\\dot\\theta_{k j}| / v_j`,
0 for a joint without a limit, :math:`v_j = \\infty`).

A planned trajectory :math:`\\theta_k` at the path's instants
:math:`t_k = k T / (P - 1)` asks for the chord velocities
:math:`|\\Delta\\theta_{k j}| (P - 1) / T`; the shortest duration the limits
allow for it is therefore

.. math::

    T^* = (P - 1) \\max_{k, j} |\\Delta\\theta_{k j}| / v_j

(:func:`shortest_duration`; with acceleration limits too, the larger of
:math:`T^*` and the acceleration limits' :math:`T_a`,
:func:`~ftp.execution.acceleration.shortest_duration_acceleration`). It is a
property of the trajectory found, so it is known after planning, not before:
a lower bound from the path and the arm would not be the shortest duration of
any trajectory. The executor's
feedback adds to the chords, so a run at :math:`T^*` can exceed the limit
slightly; certification checks what the executor ran.

The planner applies the same law to the runs it models
(:func:`run_chord_ratios`, :func:`within_velocity_limits`): a run from
:math:`\\theta(t_k)` to :math:`\\theta(t_{k+1})` made of control periods
:math:`T_1, \\dots, T_m` (:math:`\\sum_i T_i = t_{k+1} - t_k`) has the chord

.. math::

    \\frac{\\theta(t_{k+1}) - \\theta(t_k)}{t_{k+1} - t_k}
    = \\sum_i \\frac{T_i}{t_{k+1} - t_k} \\dot\\theta_i,

a weighted mean of the velocities held (weights :math:`T_i / (t_{k+1} - t_k)`,
summing to 1), so per joint its magnitude is at most
:math:`\\max_i |\\dot\\theta_{i j}|`: a chord above :math:`v_j` means some
period was above it, whatever the control rate. A run whose chord breaks a
limit is therefore not tolerated. The converse does not hold (a run within
the limits on its chord may exceed one inside, e.g. in its first period
after a failure): the chord is a necessary condition, and certification
checks the periods.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..exceptions import FtpError
from .acceleration import acceleration_ratios, shortest_duration_acceleration
from .control import Execution
from .limits import limits_in_degrees, over_limit_detail, ratio_summary
from .maxima import RunMaxima, run_maxima

__all__ = [
    "DurationTooShort",
    "VelocityMaxima",
    "chord_velocities",
    "run_chord_ratios",
    "within_velocity_limits",
    "shortest_duration",
    "check_duration",
    "velocity_ratios",
    "velocity_detail",
]


class DurationTooShort(FtpError):
    """The task's duration asks the planned trajectory to move faster than its limits allow.

    The velocity limits, or the acceleration limits (the message names the one that binds).
    """


def chord_velocities(times: np.ndarray, postures: np.ndarray) -> np.ndarray:
    """Velocities held over each interval, (..., K - 1, n) [rad/s]: the chords.

    Angle differences are wrapped to :math:`(-\\pi, \\pi]` (a continuous
    joint's record may jump by :math:`2\\pi`; a revolute joint's never moves
    by :math:`\\pi` in one period).

    Args:
        times: Instants (K,) [s], increasing.
        postures: Postures (..., K, n) [rad].
    """
    delta = np.diff(np.asarray(postures, dtype=float), axis=-2)
    delta = (delta + np.pi) % (2 * np.pi) - np.pi
    return np.asarray(delta / np.diff(np.asarray(times, dtype=float))[:, None])


def velocity_ratios(times: np.ndarray, postures: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """:math:`|\\dot\\theta| / v` of every held velocity (..., K - 1, n); 0 where there is no limit.

    Args:
        times: Instants (K,) [s].
        postures: Postures (..., K, n) [rad].
        limit: Velocity limits (n,) [rad/s], ``inf`` for none.
    """
    return np.abs(chord_velocities(times, postures)) / np.asarray(limit, dtype=float)


def run_chord_ratios(
    start: np.ndarray,
    end: np.ndarray,
    interval: float,
    limit: np.ndarray,
    locked: np.ndarray | None = None,
) -> np.ndarray:
    """The chords of runs against the velocity limits (K, n).

    :math:`|\\Delta\\theta_j| / (\\Delta t\\, v_j)` with
    :math:`\\Delta\\theta = \\mathrm{wrap}(\\theta_{end} - \\theta_{start})`.

    The chord of each run over ``interval``, against the limits, as
    :func:`velocity_ratios` computes it for the executor's periods; 0 for a
    joint without a limit and for a locked joint (it holds still: a locked
    joint's chord is not a velocity the arm commands).

    Args:
        start: Postures at the run's start (K, n) [rad].
        end: Postures at its end (K, n) [rad], unwrapped or not.
        interval: The run's duration :math:`t_{k+1} - t_k` [s], > 0.
        limit: Velocity limits (n,) [rad/s], ``inf`` for none.
        locked: Locked joints (K, n), or ``None`` for none.
    """
    postures = np.stack([np.asarray(start, dtype=float), np.asarray(end, dtype=float)], axis=-2)
    ratios = velocity_ratios(np.array([0.0, float(interval)]), postures, limit)[..., 0, :]
    if locked is not None:
        ratios = np.where(np.asarray(locked, dtype=bool), 0.0, ratios)
    return np.asarray(ratios)


def within_velocity_limits(
    start: np.ndarray,
    end: np.ndarray,
    interval: float,
    limit: np.ndarray,
    locked: np.ndarray | None = None,
) -> np.ndarray:
    """Whether each run's chord keeps every joint's velocity limit (K,).

    :func:`run_chord_ratios` at most 1 on every joint (a NaN ratio, of a run
    that already failed otherwise, does not count as over). Without any
    finite limit every run is within, and nothing is computed.

    Args:
        start: Postures at the run's start (K, n) [rad].
        end: Postures at its end (K, n) [rad].
        interval: The run's duration [s].
        limit: Velocity limits (n,) [rad/s], ``inf`` for none.
        locked: Locked joints (K, n), or ``None``.
    """
    limit = np.asarray(limit, dtype=float)
    count = len(start)
    if not np.isfinite(limit).any():
        return np.ones(count, dtype=bool)
    ratios = run_chord_ratios(start, end, interval, limit, locked)
    return np.asarray(~(ratios > 1.0).any(axis=1))


def shortest_duration(
    times: np.ndarray,
    trajectory: np.ndarray,
    limit: np.ndarray,
    acceleration_limit: np.ndarray | None = None,
) -> float:
    """The shortest duration for a trajectory [s]: :math:`\\max(T_v, T_a)`.

    :math:`T_v = T \\max_{k j} |\\dot\\theta_{k j}| / v_j` of the chords;
    :math:`T_a = T \\sqrt{\\max_{k j} |\\ddot\\theta_{k j}| / a_j}` of the
    second differences
    (:func:`~ftp.execution.acceleration.shortest_duration_acceleration`), 0
    without acceleration limits. The trajectory's samples at instants scaled
    from ``times`` to :math:`[0, T^*]` move at most at the limits (0 when no
    joint has a limit).

    Args:
        times: The trajectory's instants (P,) [s], from 0 to the duration T.
        trajectory: Postures (P, n) [rad].
        limit: Velocity limits (n,) [rad/s], ``inf`` for none.
        acceleration_limit: Acceleration limits (n,) [rad/s^2], ``inf`` or
            ``None`` for none.
    """
    times = np.asarray(times, dtype=float)
    ratios = velocity_ratios(times, trajectory, limit)
    by_velocity = float((times[-1] - times[0]) * ratios.max(initial=0.0))
    if acceleration_limit is None:
        return by_velocity
    return max(by_velocity, shortest_duration_acceleration(times, trajectory, acceleration_limit))


def check_duration(
    times: np.ndarray,
    trajectory: np.ndarray,
    limit: np.ndarray,
    joint_names: Sequence[str],
    acceleration_limit: np.ndarray | None = None,
) -> None:
    """Refuse a planned trajectory whose chords break the limits, naming :math:`T^*`.

    The chord velocities against ``limit`` and, with ``acceleration_limit``,
    the second differences against it; the message names the limits that
    bind (the larger of :math:`T_v` and :math:`T_a`, see :func:`shortest_duration`).

    Raises:
        DurationTooShort: If some :math:`|\\Delta\\theta_{k j}| / \\Delta t_k > v_j`
            or some :math:`|\\ddot\\theta_{k j}| > a_j`; the message gives the
            duration, the shortest duration for this trajectory, the limits
            that bind, and the joint and interval (or instant) that bind.
    """
    times = np.asarray(times, dtype=float)
    ratios = velocity_ratios(times, trajectory, limit)
    accelerations = (
        np.zeros((max(len(times) - 2, 0), len(joint_names)))
        if acceleration_limit is None
        else acceleration_ratios(times, trajectory, acceleration_limit)
    )
    fast = float(ratios.max(initial=0.0))
    sharp = float(accelerations.max(initial=0.0))
    if fast <= 1.0 + 1e-9 and sharp <= 1.0 + 1e-9:  # rounding of a duration set to T*
        return
    duration = float(times[-1] - times[0])
    by_velocity, by_acceleration = duration * fast, duration * np.sqrt(sharp)
    if by_velocity >= by_acceleration:
        k, j = (int(i) for i in np.unravel_index(int(np.argmax(ratios)), ratios.shape))
        kind = "velocity"
        where = (
            f"{joint_names[j]} at {ratios[k, j]:.3g} x its limit "
            f"{np.rad2deg(limit[j]):.4g} deg/s between t = {times[k]:.3f} and {times[k + 1]:.3f} s"
        )
    else:
        assert acceleration_limit is not None
        row, column = np.unravel_index(int(np.argmax(accelerations)), accelerations.shape)
        k, j = int(row) + 1, int(column)
        kind = "acceleration"
        where = (
            f"{joint_names[j]} at {accelerations[k - 1, j]:.3g} x its limit "
            f"{np.rad2deg(acceleration_limit[j]):.4g} deg/s^2 at t = {times[k]:.3f} s"
        )
    if acceleration_limit is not None and np.isfinite(acceleration_limit).any():
        where += (
            f"; the velocity limits need {by_velocity:.6g} s, "
            f"the acceleration limits {by_acceleration:.6g} s"
        )
    raise DurationTooShort(
        f"duration {duration:g} s is too short for the {kind} limits: the planned trajectory "
        f"needs {max(by_velocity, by_acceleration):.6g} s at least ({where}); "
        'give that duration, or duration = "shortest"'
    )


def velocity_detail(ratios: np.ndarray, velocities: np.ndarray, joint_names: Sequence[str]) -> str:
    """The joints over their velocity limits in one period (:func:`over_limit_detail`).

    Args:
        ratios: :math:`|\\dot\\theta_j| / v_j` (n,).
        velocities: :math:`\\dot\\theta_j` (n,) [rad/s].
        joint_names: The joints' names (n,).
    """
    return over_limit_detail(ratios, velocities, joint_names)


@dataclass(frozen=True)
class VelocityMaxima:
    """The largest :math:`|\\dot\\theta_j| / v_j` of a verification, per joint.

    Attributes:
        limit: Velocity limits (n,) [rad/s], ``inf`` for none.
        nominal: Over the run without failure (n,).
        after_failure: Over every failure run, the periods from its failure
            on (a joint locked at the period's start) (n,); 0 without failure runs.
    """

    limit: np.ndarray
    nominal: np.ndarray
    after_failure: np.ndarray

    @classmethod
    def of(
        cls,
        run: Execution,
        limit: np.ndarray,
        nominal_row: int = 0,
        maxima: RunMaxima | None = None,
    ) -> VelocityMaxima:
        """The maxima of a batch ``run`` whose row ``nominal_row`` has no failure.

        Args:
            run: The executor's record (B, T, n).
            limit: Velocity limits (n,) [rad/s], ``inf`` for none.
            nominal_row: The run without failure.
            maxima: :func:`~ftp.execution.maxima.run_maxima` of ``run``
                (``limit``, ``nominal_row``) when already computed.
        """
        limit = np.asarray(limit, dtype=float)
        if maxima is None:
            maxima = run_maxima(run, limit, None, nominal_row)
        others = np.delete(maxima.velocity, nominal_row, axis=0)
        return cls(limit, maxima.velocity[nominal_row], others.max(axis=0, initial=0.0))

    def summary(self, joint_names: Sequence[str]) -> dict[str, Any]:
        """``verify.json``'s ``"velocity"``: the limits [deg/s] and the largest ratios."""
        return {
            "limits_deg_s": limits_in_degrees(self.limit, joint_names),
            "ratio": "|theta_dot| / limit, the velocity held over each control period",
            "nominal": ratio_summary(self.nominal, joint_names),
            "after_failure": ratio_summary(self.after_failure, joint_names),
        }
