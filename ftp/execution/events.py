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

from ..kernels import run_rows
from ..kernels.records import NO_OFFENCE, first_offence_kernel
from ..model.robot import Robot
from .acceleration import acceleration_detail, acceleration_ratios, held_accelerations
from .control import Execution
from .velocity import chord_velocities, velocity_detail, velocity_ratios

__all__ = ["Event", "KINDS", "first_event", "first_events", "limits_detail"]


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


#: The kinds of :class:`Event`, in the order of the kernel's numbers (ftp.kernels.records).
KINDS = ("tracking", "joint_limit", "collision", "singularity", "velocity", "acceleration")


def first_events(
    run: Execution,
    tolerance: float,
    sigma_min: float,
    robot: Robot,
    rows: Sequence[int] | np.ndarray | None = None,
) -> list[Event | None]:
    """The earliest offending event of each run of ``rows`` (every run by default), or ``None``.

    A run is checked tick by tick, at each tick in this order: the position
    error above ``tolerance``, a joint beyond its limits, a collision,
    :math:`\\sigma_{min}` below ``sigma_min``, a velocity held over the period
    from the tick above its limit (:func:`~ftp.execution.velocity.velocity_ratios`
    above 1) and, when some joint has an acceleration limit, the acceleration
    commanded at the tick above it
    (:func:`~ftp.execution.acceleration.acceleration_ratios`; not at a tick
    at which the locked joints change: a lock's velocity step is no
    acceleration); the first tick at which one holds, and the first that holds
    there, is the event (a NaN offends no check). All runs are scanned at once
    (:func:`ftp.kernels.records.first_offence_kernel`, one pass per run up to
    its first offence, threaded over the runs); the detail is written for the
    offending runs only.

    A joint-limit event names the joints beyond their limits (``robot``'s,
    which the executor checked), each with its angle, the limit and the
    excess in degrees (:func:`limits_detail`); a velocity event names the
    joints over their limits with :math:`|\\dot\\theta|` and
    :math:`|\\dot\\theta| / v` (:func:`~ftp.execution.velocity.velocity_detail`),
    an acceleration event those over theirs with :math:`|\\ddot\\theta|` and
    :math:`|\\ddot\\theta| / a` (:func:`~ftp.execution.acceleration.acceleration_detail`).

    Args:
        run: The executor's record (B, T, n).
        tolerance: Position tolerance [m].
        sigma_min: The planner's singularity margin [m/rad].
        robot: The arm (joint limits, velocity and acceleration limits, names).
        rows: The runs to check; every run when ``None``.
    """
    batch = run.postures.shape[0]
    chosen = np.arange(batch) if rows is None else np.asarray(rows, dtype=np.int64).reshape(-1)
    velocity_limit = np.ascontiguousarray(robot.velocity_limit, dtype=float)
    acceleration_limit = np.ascontiguousarray(robot.acceleration_limit, dtype=float)
    ticks = np.empty(len(chosen), dtype=np.int64)
    kinds = np.empty(len(chosen), dtype=np.int64)
    run_rows(
        first_offence_kernel,
        len(chosen),
        np.ascontiguousarray(chosen, dtype=np.int64),
        np.ascontiguousarray(run.times, dtype=float),
        np.ascontiguousarray(run.postures, dtype=float),
        np.ascontiguousarray(run.position_error, dtype=float),
        np.ascontiguousarray(run.within_limits, dtype=bool),
        np.ascontiguousarray(run.collision, dtype=bool),
        np.ascontiguousarray(run.sigma_min, dtype=float),
        np.ascontiguousarray(run.locked, dtype=bool),
        float(tolerance),
        float(sigma_min),
        velocity_limit,
        bool(np.isfinite(velocity_limit).any()),
        acceleration_limit,
        bool(np.isfinite(acceleration_limit).any()),
        ticks,
        kinds,
    )
    return [
        None
        if tick == NO_OFFENCE
        else _event(run, int(b), int(tick), KINDS[int(kind)], tolerance, sigma_min, robot)
        for b, tick, kind in zip(chosen, ticks, kinds, strict=True)
    ]


def first_event(
    run: Execution, b: int, tolerance: float, sigma_min: float, robot: Robot
) -> Event | None:
    """The earliest offending event of run ``b``, or ``None`` (:func:`first_events` of one run)."""
    return first_events(run, tolerance, sigma_min, robot, [b])[0]


def _event(
    run: Execution,
    b: int,
    tick: int,
    kind: str,
    tolerance: float,
    sigma_min: float,
    robot: Robot,
) -> Event:
    """The :class:`Event` of run ``b``'s offence of ``kind`` at ``tick``, with its sentence."""
    t = float(run.times[tick])
    if kind == "tracking":
        detail = f"position error {run.position_error[b, tick]:.3g} m > {tolerance:g} m"
    elif kind == "joint_limit":
        detail = limits_detail(run.postures[b, tick], robot.lower, robot.upper, robot.joint_names)
    elif kind == "collision":
        detail = "a link touches an obstacle"
    elif kind == "velocity":
        window = (run.times[tick : tick + 2], run.postures[b, tick : tick + 2])
        ratios = velocity_ratios(*window, robot.velocity_limit)
        detail = velocity_detail(ratios[0], chord_velocities(*window)[0], robot.joint_names)
    elif kind == "acceleration":
        window = (run.times[tick - 1 : tick + 2], run.postures[b, tick - 1 : tick + 2])
        ratios = acceleration_ratios(*window, robot.acceleration_limit)
        detail = acceleration_detail(ratios[0], held_accelerations(*window)[0], robot.joint_names)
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
