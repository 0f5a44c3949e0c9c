"""What went wrong in a run of the executor: the first offending event.

A run is checked tick by tick: the end-effector position error against the
tolerance, the joint limits, the collisions, the smallest singular value
of the active task Jacobian against the planner's margin, and the joint
velocities the executor held over each control period against the velocity
limits (:mod:`ftp.execution.velocity`; the event's instant is the period's
start), and the accelerations it commanded at each tick (the change of the
held velocity) against the acceleration limits
(:mod:`ftp.execution.acceleration`; the tick at which a joint locks or frees
is a velocity step and is not checked). The earliest
offence is the run's :class:`Event`; a run without one completes.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..model.robot import Robot
from .acceleration import acceleration_detail, acceleration_ratios, held_accelerations, step_ticks
from .control import Execution
from .velocity import chord_velocities, velocity_detail, velocity_ratios

__all__ = ["Event", "first_event", "limits_detail"]


@dataclass(frozen=True)
class Event:
    """The first thing that went wrong in a run.

    Attributes:
        time: When [s].
        kind: ``"tracking"``, ``"joint_limit"``, ``"collision"``, ``"singularity"``
            ``"velocity"`` or ``"acceleration"``.
        detail: A sentence for people.
    """

    time: float
    kind: str
    detail: str


def first_event(
    run: Execution, b: int, tolerance: float, sigma_min: float, robot: Robot
) -> Event | None:
    """The earliest offending event of run ``b``, or ``None``.

    A joint-limit event names the joints beyond their limits (``robot``'s,
    which the executor checked), each with its angle, the limit and the
    excess in degrees (:func:`limits_detail`); a velocity event names the
    joints over their limits with :math:`|\\dot\\theta|` and
    :math:`|\\dot\\theta| / v` (:func:`~ftp.execution.velocity.velocity_detail`),
    an acceleration event those over theirs with :math:`|\\ddot\\theta|` and
    :math:`|\\ddot\\theta| / a` (:func:`~ftp.execution.acceleration.acceleration_detail`);
    without an acceleration limit (every :math:`a_j = \\infty`) none is computed.
    """
    ratios = velocity_ratios(run.times, run.postures[b], robot.velocity_limit)  # (T - 1, n)
    too_fast = np.append(ratios.max(axis=1, initial=0.0) > 1.0, False)
    checks = {
        "tracking": run.position_error[b] > tolerance,
        "joint_limit": ~run.within_limits[b],
        "collision": run.collision[b],
        "singularity": run.sigma_min[b] < sigma_min,
        "velocity": too_fast,
    }
    limited = bool(np.isfinite(robot.acceleration_limit).any())
    if limited:
        accelerating = acceleration_ratios(run.times, run.postures[b], robot.acceleration_limit)
        accelerating[step_ticks(run.locked[b])] = 0.0  # a lock's velocity step is no acceleration
        over = accelerating.max(axis=1, initial=0.0) > 1.0  # ticks 1 .. T - 2
        checks["acceleration"] = np.concatenate([[False], over, [False]])[: len(run.times)]
    first = {kind: int(np.argmax(bad)) for kind, bad in checks.items() if bad.any()}
    if not first:
        return None
    kind = min(first, key=lambda k: first[k])
    tick = first[kind]
    t = float(run.times[tick])
    if kind == "tracking":
        detail = f"position error {run.position_error[b, tick]:.3g} m > {tolerance:g} m"
    elif kind == "joint_limit":
        detail = limits_detail(run.postures[b, tick], robot.lower, robot.upper, robot.joint_names)
    elif kind == "collision":
        detail = "a link touches an obstacle"
    elif kind == "velocity":
        velocities = chord_velocities(run.times[tick : tick + 2], run.postures[b, tick : tick + 2])
        detail = velocity_detail(ratios[tick], velocities[0], robot.joint_names)
    elif kind == "acceleration":
        around = held_accelerations(
            run.times[tick - 1 : tick + 2], run.postures[b, tick - 1 : tick + 2]
        )
        detail = acceleration_detail(accelerating[tick - 1], around[0], robot.joint_names)
    else:
        detail = f"sigma_min {run.sigma_min[b, tick]:.3g} < {sigma_min:g} (singular)"
    return Event(t, kind, detail)


def _decimals(excess_deg: float) -> int:
    """Decimals that show an excess [deg]: one from 0.1 deg, more below (at most 6)."""
    if not excess_deg < 0.1:
        return 1
    if excess_deg <= 0.0:
        return 6
    return int(min(6, np.ceil(-np.log10(excess_deg)) + 1))


def limits_detail(
    q: np.ndarray, lower: np.ndarray, upper: np.ndarray, joint_names: Sequence[str]
) -> str:
    """The joints of posture ``q`` beyond their limits, by name, with the limit and the excess.

    E.g. ``"shoulder_lift_joint 181.3 deg > upper 180.0 deg by 1.3 deg"``
    (joints within their limits are not named; several are joined by ``"; "``).

    Args:
        q: The posture [rad], (n,).
        lower: Lower limits [rad], (n,).
        upper: Upper limits [rad], (n,).
        joint_names: The joints' names (n,).
    """
    q_deg, lower_deg, upper_deg = np.rad2deg(q), np.rad2deg(lower), np.rad2deg(upper)
    parts = []
    for j, name in enumerate(joint_names):
        if q[j] > upper[j]:
            sign, label, limit = ">", "upper", upper_deg[j]
        elif q[j] < lower[j]:
            sign, label, limit = "<", "lower", lower_deg[j]
        else:
            continue
        excess = abs(float(q_deg[j] - limit))
        d = _decimals(excess)
        parts.append(
            f"{name} {q_deg[j]:.{d}f} deg {sign} {label} {limit:.{d}f} deg by {excess:.{d}f} deg"
        )
    return "; ".join(parts) or "no joint beyond its limits"
