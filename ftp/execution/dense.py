"""The planned trajectory at a controller's rate, on the path: :class:`PathReference`.

The executor pulls the arm onto two references at once: the path
:math:`p(t)` in the task space and the planned trajectory
:math:`\\theta_{ft}(t)` (linear between the planned postures) in the null
space. The linear joint interpolation alone leaves the path between the
steps; the posture the law rests on is the one where both pulls vanish: on
the path, :math:`x(\\theta) = p(t)`, and with no null-space component left of
:math:`\\theta_{ft}(t) - \\theta`. :class:`PathReference` computes it by the
law's own damped least-norm Newton steps from :math:`\\theta_{ft}(t)`,

.. math::

    \\theta^{(0)} = \\theta_{ft}(t), \\qquad
    \\theta^{(i+1)} = \\theta^{(i)} + J^*(\\theta^{(i)})\\,(p(t) - x(\\theta^{(i)})),

each step in the range of :math:`J^T`, until the task error is below
:data:`PROJECTION_TOLERANCE`. At a step time :math:`\\theta_{ft}` is the
planned posture, already on the path (within that tolerance: 1e-15 m on
tasks/ur5_axis.toml), so it is not moved: the reference
passes through the planned postures.

Velocities are the derivative of this reference in time, by a second-order
one-sided difference over :data:`DIFFERENCE_STEP` inside the planner step
that holds t (from the right; from the left at a step's end when the step is
too short): :math:`\\dot\\theta_{ft}` jumps at every planned posture, so the
reference's velocity is one-sided there, and there are no accelerations to
give (they are impulses at the steps).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..exceptions import FtpError
from ..model.robot import Robot
from ..path import CartesianPath
from ..preimage import KinematicMap
from .control import JointReference
from .resolution import DampedLeastSquares

__all__ = [
    "DIFFERENCE_STEP",
    "PROJECTION_TOLERANCE",
    "DenseSamples",
    "PathReference",
    "sample_times",
]

#: Task error at which the projection onto the path stops [m, or rad for an axis].
PROJECTION_TOLERANCE = 1e-9
#: Most Newton steps of the projection.
PROJECTION_ITERATIONS = 60
#: Task error at which the projections of the velocities' differences stop.
DIFFERENCE_TOLERANCE = 1e-13
#: Time step of the velocities' one-sided differences [s].
DIFFERENCE_STEP = 1e-5


class DenseSamples(NamedTuple):
    """A trajectory sampled for a controller.

    Attributes:
        times: Sample times (K,) [s], increasing, from 0 to the duration.
        positions: Joint angles (K, n) [rad] (continuous: unwrapped in time).
        velocities: Joint velocities (K, n) [rad/s].
        position_error: End-effector position error of each sample (K,) [m].
    """

    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    position_error: np.ndarray


def sample_times(
    duration: float, rate_hz: float, step_times: np.ndarray | None = None
) -> np.ndarray:
    """The instants ``k / rate_hz`` from 0 to ``duration`` (both), with ``step_times`` merged in.

    Instants within 1e-9 s of a step time are that step time.

    Raises:
        FtpError: If the rate is not a positive finite number.
    """
    if not (np.isfinite(rate_hz) and rate_hz > 0):
        raise FtpError(f"the rate must be a positive finite number [Hz] (got {rate_hz})")
    count = int(np.floor(duration * rate_hz + 1e-9))
    grid = np.arange(count + 1) / rate_hz
    if duration - grid[-1] > 1e-9:
        grid = np.append(grid, duration)
    if step_times is None or len(step_times) == 0:
        return grid
    steps = np.asarray(step_times, dtype=float)
    near = np.min(np.abs(grid[:, None] - steps[None, :]), axis=1) <= 1e-9
    return np.unique(np.concatenate([grid[~near], steps]))


class PathReference:
    """The planned trajectory projected onto the path, at any instant.

    Args:
        robot: The arm.
        path: The Cartesian path.
        reference: The planned trajectory :math:`\\theta_{ft}` (linear between steps).
        resolution: The law whose damped inverse makes the Newton steps.
    """

    def __init__(
        self,
        robot: Robot,
        path: CartesianPath,
        reference: JointReference,
        resolution: DampedLeastSquares,
    ) -> None:
        self.robot = robot
        self.path = path
        self.reference = reference
        self.resolution = resolution
        self.kmap = KinematicMap(robot.chain, robot.space)

    def at(self, t: np.ndarray, tolerance: float = PROJECTION_TOLERANCE) -> np.ndarray:
        """Postures (K, n) [rad] on the path at times ``t`` (K,) [s].

        Args:
            t: Times (K,) [s].
            tolerance: Task error at which the Newton steps stop.

        Raises:
            FtpError: If a projection does not reach the path (near a
                singularity): the time and the error are named.
        """
        times = np.atleast_1d(np.asarray(t, dtype=float))
        q = np.atleast_2d(self.reference.at(times))
        targets = np.asarray(self.path.position(times))
        for _ in range(PROJECTION_ITERATIONS):
            err, jac = self.kmap.error_and_jacobian(q, targets)
            norm = np.linalg.norm(err, axis=1)
            if norm.max() <= tolerance:
                return q
            live = norm > tolerance
            step, _ = self.resolution.apply_inverse(jac[live], err[live])
            q[live] = q[live] + step
        err, _ = self.kmap.error_and_jacobian(q, targets, jacobian=False)
        norm = np.linalg.norm(err, axis=1)
        if norm.max() > 1e3 * PROJECTION_TOLERANCE:
            worst = int(np.argmax(norm))
            raise FtpError(
                f"the planned trajectory cannot be projected onto the path at "
                f"t = {times[worst]:.6f} s (task error {norm[worst]:.3g} after "
                f"{PROJECTION_ITERATIONS} Newton steps)"
            )
        return q

    def velocity(self, t: np.ndarray) -> np.ndarray:
        """Velocities (K, n) [rad/s] of the reference at ``t`` (K,) [s] (see the module)."""
        times = np.atleast_1d(np.asarray(t, dtype=float))
        steps = self.reference.times
        h = DIFFERENCE_STEP
        k = np.clip(np.searchsorted(steps, times, side="right") - 1, 0, len(steps) - 2)
        room_right = steps[k + 1] - times >= 2 * h
        # from the right inside the step, else from the left (inside the step before)
        sign = np.where(room_right, 1.0, -1.0)
        points = np.concatenate([times, times + sign * h, times + 2 * sign * h])
        # converged to rounding, so that the three points do not differ by where they stopped
        q = self.at(points, DIFFERENCE_TOLERANCE).reshape(3, len(times), -1)
        derivative = (-3.0 * q[0] + 4.0 * q[1] - q[2]) / (2.0 * h)
        return np.asarray(derivative * sign[:, None])

    def sample(self, rate_hz: float) -> DenseSamples:
        """The reference at ``rate_hz`` from 0 to the path's end, the step times merged in."""
        times = sample_times(self.path.duration, rate_hz, self.reference.times)
        positions = self.at(times)
        tips = self.robot.tip_positions_world(positions)
        error = np.linalg.norm(tips - np.asarray(self.path.position(times)), axis=1)
        return DenseSamples(times, positions, self.velocity(times), error)
