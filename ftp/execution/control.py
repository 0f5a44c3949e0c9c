"""The executor: paper eq. (8) run as a discrete controller, with failures.

.. math::

    \\dot\\theta = J^*(\\dot p + \\alpha (p - x))
        + (I - J^* J)\\,(\\dot\\theta_{ft} + \\beta z(\\theta)),
    \\qquad z(\\theta) = \\theta_{ft} - \\theta \\text{ (by default)}

is evaluated at ``rate_hz``. This is eq. (8) with the planned trajectory's
velocity :math:`\\dot\\theta_{ft}` fed forward in the null space, as
:math:`\\dot p` is in the task space: with the pull alone the arm lags
:math:`\\theta_{ft}` by about :math:`\\dot\\theta_{ft} / \\beta` (0.9° on
``rmms_circle_repeated``), so a joint would lock at another angle than the
one the planner certified; with the feed-forward the lag is second order.
The joint velocities are held for one period
(:math:`\\theta_{k+1} = \\theta_k + \\dot\\theta_k / f`), as a velocity-
controlled arm does, and :math:`\\dot p` and :math:`\\dot\\theta_{ft}` are
chord velocities over that period. A failure of joint j at :math:`t^*` zeroes its Jacobian
column and holds :math:`\\theta_j`; while a joint is locked the null-space
term is off (least-norm motion), exactly as the planner assumed (it matters
only when the reduced arm is still redundant); a temporary failure ends at
:math:`t_2` and
the null-space term then pulls the arm smoothly back onto :math:`\\theta_{ft}`.
The law is :class:`~ftp.execution.resolution.DampedLeastSquares`, the very object the
planner assumed after a failure.

The null-space direction :math:`z` may be replaced by a *drive* (the
baselines of :mod:`ftp.baselines` climb a measure or pull toward a box
centre this way), so that every trajectory of the project is integrated by
this one loop.

Many runs (one per injected failure) are simulated together as one batch.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Generic, NamedTuple, TypeVar

import numpy as np

from .. import kernels
from ..angles import wrap
from ..exceptions import FtpError, ShapeError
from ..model.robot import Robot
from ..path import CartesianPath
from ..preimage import KinematicMap
from .resolution import DampedLeastSquares

#: Postures whose joint limits and collisions are checked in one call (bounds the memory).
CHECK_BLOCK = 1 << 16
#: Runs the compiled executor simulates between two progress reports.
RUN_BLOCK = 256
#: Runs below which the compiled executor's block stays on one thread (a run is long).
PARALLEL_RUNS = 8

__all__ = [
    "CHECK_BLOCK",
    "RUN_BLOCK",
    "PARALLEL_RUNS",
    "Failure",
    "JointReference",
    "Execution",
    "Executor",
    "NullSpaceDrive",
    "resolve_joint",
]

NullSpaceDrive = Callable[[np.ndarray], np.ndarray]
"""Maps postures (B, n) [rad] to null-space velocity directions z (B, n)."""


def resolve_joint(joint: int | str, joint_names: Sequence[str]) -> int:
    """The model-order index (from 0) of a joint given by index or URDF name.

    Args:
        joint: Index from 0, or a joint name of ``joint_names``.
        joint_names: The robot's joint names, in model order.

    Raises:
        FtpError: If the name is unknown or the index out of range; the
            message lists the valid names and ``0..n-1``.
    """
    n = len(joint_names)
    valid = f"valid: {', '.join(joint_names)} or 0..{n - 1}"
    if isinstance(joint, str):
        if joint in joint_names:
            return list(joint_names).index(joint)
        raise FtpError(f"unknown failure joint {joint!r} ({valid})")
    if isinstance(joint, (bool, np.bool_)) or not isinstance(joint, (int, np.integer)):
        raise FtpError(f"failure joint must be an index or a name, got {joint!r} ({valid})")
    if not 0 <= int(joint) < n:
        raise FtpError(f"failure joint {int(joint)} out of range ({valid})")
    return int(joint)


JointId = TypeVar("JointId", int, str)


@dataclass(frozen=True)
class Failure(Generic[JointId]):
    """A joint locks at ``time`` and, if ``recovery_time`` is set, frees again.

    ``Failure(2, t)`` and ``Failure("joint3", t)`` are the same failure on an
    arm whose third joint is ``joint3``; the type parameter records which
    form was given (``Failure[int]`` after :meth:`resolved`).

    Attributes:
        joint: The failing joint: its index from 0 (model order) or its URDF
            joint name; the :class:`Executor` resolves it with
            :func:`resolve_joint`.
        time: Failure instant :math:`t^*` [s].
        recovery_time: Instant :math:`t_2` the joint works again [s], or
            ``None`` for a permanent failure.
    """

    joint: JointId
    time: float
    recovery_time: float | None = None

    def resolved(self, joint_names: Sequence[str]) -> Failure[int]:
        """This failure with its joint given by index from 0.

        Raises:
            FtpError: If the joint is unknown (see :func:`resolve_joint`).
        """
        return Failure(resolve_joint(self.joint, joint_names), self.time, self.recovery_time)

    def locked(self, t: float) -> bool:
        """Whether the joint is locked at time ``t`` [s]."""
        return t >= self.time and (self.recovery_time is None or t < self.recovery_time)


@dataclass(frozen=True)
class JointReference:
    """A joint trajectory :math:`\\theta_{ft}(t)`, linear between its samples.

    Attributes:
        times: Sample times (K,) [s], increasing.
        postures: Postures (K, n) [rad]; unwrapped on construction so that
            interpolation never sweeps the long way around.
    """

    times: np.ndarray
    postures: np.ndarray

    def __post_init__(self) -> None:
        times = np.asarray(self.times, dtype=float)
        postures = np.asarray(self.postures, dtype=float)
        if postures.ndim != 2 or postures.shape[0] != times.shape[0]:
            raise ShapeError("postures", f"({times.shape[0]}, n)", postures.shape)
        if np.any(np.diff(times) <= 0):
            raise FtpError("reference times must be strictly increasing")
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "postures", np.unwrap(postures, axis=0))

    def at(self, t: float | np.ndarray) -> np.ndarray:
        """Posture (n,) at time ``t`` [s], or postures (K, n) at times (K,).

        Held constant outside the samples.
        """
        values = np.array([np.interp(t, self.times, q) for q in self.postures.T])
        return values if np.ndim(t) == 0 else values.T


@dataclass
class Execution:
    """Record of a batch of runs of the executor.

    Attributes:
        times: Control instants (T,) [s].
        postures: Joint angles (B, T, n) [rad].
        position_error: End-effector position error :math:`|p(t) - x|` (B, T) [m].
        sigma_min: Smallest singular value of the active (locked) task
            Jacobian (B, T) [m/rad].
        within_limits: Joint limits held (B, T).
        collision: A link touched an obstacle (B, T).
        locked: Locked-joint masks (B, T, n).
        rate_hz: Control rate [Hz].
    """

    times: np.ndarray
    postures: np.ndarray
    position_error: np.ndarray
    sigma_min: np.ndarray
    within_limits: np.ndarray
    collision: np.ndarray
    locked: np.ndarray
    rate_hz: float

    @property
    def max_position_error(self) -> np.ndarray:
        """Largest position error of each run (B,) [m]."""
        return self.position_error.max(axis=1)


class Executor:
    """Runs eq. (8) along a path, optionally with injected joint failures.

    Each control tick evaluates

    .. math::

        \\dot\\theta = J^*(\\dot p + \\alpha (p - x))
            + (I - J^* J)\\,(v + \\beta z(\\theta)),

    with :math:`J` the task Jacobian (locked columns zeroed), :math:`J^*`
    its damped inverse, :math:`\\alpha` the law's ``gain``, :math:`\\beta`
    its ``nullspace_gain`` and :math:`p - x` the position error. The
    null-space direction is

    - :math:`z = \\operatorname{wrap}(\\theta_{ft}(t) - \\theta)`, the pull
      onto the planned trajectory, by default, with the feed-forward
      :math:`v = (\\theta_{ft}(t + T) - \\theta_{ft}(t)) / T` over the
      control period T (:math:`v = 0` otherwise);
    - :math:`z = d(\\theta)` when :meth:`run` is given a ``drive`` d: a
      mapping from postures (B, n) [rad] to directions (B, n), e.g. a
      gradient to climb; a caller wanting its own gain passes a law with
      ``dataclasses.replace(law, nullspace_gain=gain)``;
    - :math:`z = 0` (least-norm motion) with neither a reference nor a drive.

    In every case :math:`z = 0` in a run while one of its joints is locked:
    the reduced arm moves by least norm, as the planner assumed. Then
    :math:`\\theta_{k+1} = \\theta_k + T_k \\dot\\theta_k` over the period
    :math:`T_k` (see :meth:`ticks`).

    Args:
        robot: The arm (limits, obstacles and task space).
        path: The Cartesian path :math:`p(t)`.
        resolution: The redundancy-resolution law (shared with the planner).
        rate_hz: Control rate [Hz].
        check_collisions: Check every tick with coal (costly, but complete).
        compiled: Simulate the runs in the compiled kernel
            (:func:`ftp.kernels.execute_kernel`) where it applies: no
            ``drive``, the runs share one start and a nominal run, and the
            task space has a ``kernel_kind``; ``False``: always the numpy
            loop, the reference the kernel is tested against (to 1e-12).
    """

    def __init__(
        self,
        robot: Robot,
        path: CartesianPath,
        resolution: DampedLeastSquares,
        rate_hz: float = 150.0,
        check_collisions: bool = True,
        compiled: bool = True,
    ) -> None:
        if not (np.isfinite(rate_hz) and rate_hz > 0):
            raise FtpError(f"rate_hz must be a positive finite number [Hz] (got {rate_hz})")
        self.robot = robot
        self.path = path
        self.resolution = resolution
        self.rate_hz = float(rate_hz)
        self.check_collisions = check_collisions
        self.compiled = bool(compiled)
        self.kmap = KinematicMap(robot.chain, robot.space)

    @property
    def period(self) -> float:
        """Control period [s]."""
        return 1.0 / self.rate_hz

    def ticks(self, duration: float) -> np.ndarray:
        """Control instants from 0 to ``duration`` [s], both included.

        Every period is ``1 / rate_hz`` but the last, which ends at ``duration``.
        """
        count = int(np.floor(duration * self.rate_hz + 1e-9))
        ticks = np.arange(count + 1) * self.period
        if duration - ticks[-1] > 1e-9 * max(1.0, duration):
            ticks = np.append(ticks, duration)  # a last, shorter period ends on the path's end
        return ticks

    def run(
        self,
        reference: JointReference | None,
        failures: Sequence[Failure | None] = (None,),
        duration: float | None = None,
        start: np.ndarray | None = None,
        progress: Callable[[int, int], None] | None = None,
        drive: NullSpaceDrive | None = None,
    ) -> Execution:
        """Simulate one run per entry of ``failures`` (``None``: no failure).

        Args:
            reference: :math:`\\theta_{ft}(t)`, the planned trajectory, or
                ``None``: no pull onto a reference (then ``start`` is required).
            failures: The failure injected in each run; joints by index from 0
                or by name.
            duration: Simulated time [s]; the path's duration by default.
            start: Start posture (n,), or one per run (B, n); the reference's
                first posture by default.
            progress: Called as ``progress(ticks done, ticks in all)``.
            drive: Null-space direction :math:`z(\\theta)` (B, n) of postures
                (B, n), used in place of the pull onto ``reference``; scaled
                by the law's ``nullspace_gain`` and off while a joint is locked.

        Returns:
            The :class:`Execution` record of all runs.

        Raises:
            FtpError: If a failure names an unknown joint, or neither a
                reference nor a start posture is given.
            ShapeError: If ``start`` has the wrong shape.
        """
        n = self.robot.n
        duration = self.path.duration if duration is None else float(duration)
        times = self.ticks(duration)
        batch = len(failures)
        if start is not None:
            first = np.asarray(start, dtype=float)
        elif reference is not None:
            first = reference.at(0.0)
        else:
            raise FtpError("Executor.run needs a start posture when there is no reference")
        if first.shape not in ((n,), (batch, n)):
            raise ShapeError("start", f"({n},) or ({batch}, {n})", first.shape)
        q = np.array(np.broadcast_to(first, (batch, n)))
        names = self.robot.joint_names
        joints = np.array([-1 if f is None else resolve_joint(f.joint, names) for f in failures])
        windows = _LockWindows.of(failures, joints)
        record = _Recorder(batch, len(times), n, self.robot.space.position_dim)
        # Runs share a start and every row is computed on its own, so until
        # its joint locks a run is the nominal run, bit for bit: it is not
        # simulated but copied from the nominal row (when there is one) at the end.
        nominal = next((b for b, f in enumerate(failures) if f is None), None)
        # (not with a drive: it is called with the rows simulated, and may be per run)
        share = nominal is not None and first.ndim == 1 and drive is None
        inputs = _TickInputs.of(self, times, reference if drive is None else None)
        if share and self.compiled and self.robot.space.kernel_kind is not None:
            assert nominal is not None
            self._compiled_runs(record, inputs, times, first, windows, nominal, progress)
        else:
            self._numpy_runs(
                record, inputs, times, q, windows, nominal if share else None, progress, drive
            )
        execution = record.finish(
            times, self.rate_hz, windows, nominal if share else None, self._limits_and_collisions
        )
        if progress is not None:  # the last tick is done when its checks are
            progress(len(times), len(times))
        return execution

    def _numpy_runs(
        self,
        record: _Recorder,
        inputs: _TickInputs,
        times: np.ndarray,
        q: np.ndarray,
        windows: _LockWindows,
        nominal: int | None,
        progress: Callable[[int, int], None] | None,
        drive: NullSpaceDrive | None,
    ) -> None:
        """The runs tick by tick, all live runs at once in numpy, into ``record``.

        With a ``nominal`` run, a run is simulated from the first tick at or
        after its failure, from the nominal run's posture there.
        """
        batch, n = q.shape
        share = nominal is not None
        law = self.resolution
        pull = law.nullspace_gain > 0
        live = np.ones(batch, dtype=bool)
        for tick, t in enumerate(times):
            if share:
                now_live = windows.start <= t
                now_live[nominal] = True
                joining = now_live & ~live
                if joining.any():
                    q[joining] = q[nominal]
                live = now_live
            rows = np.flatnonzero(live)
            record.simulated[rows, tick] = True
            locked = windows.mask(rows, float(t), n)
            q_live = q[rows]
            err, jac = self.kmap.error_and_jacobian(q_live, inputs.targets[tick])
            locked_jac = law.lock(jac, locked)
            last = tick + 1 == len(times)
            command = law.gain * err
            if not last:  # (the last tick's sigma_min does not depend on the command)
                command = command + inputs.task_velocity[tick]
            qdot, sigma = law.apply_inverse(locked_jac, command)
            record.store(tick, rows, q_live, err, sigma)
            if progress is not None and tick % 25 == 0 and not last:
                progress(tick + 1, len(times))
            if last:
                break
            period = float(times[tick + 1] - t)
            qdot = np.where(locked, 0.0, qdot)
            if drive is not None:
                qdot = qdot + self.nullspace_term(
                    locked_jac, q_live, locked, float(t), period, None, drive
                )
            elif inputs.reference is not None and inputs.feed_forward is not None and pull:
                command = inputs.feed_forward[tick] + law.nullspace_gain * wrap(
                    inputs.reference[tick] - q_live
                )
                qdot = qdot + _projected(law, locked_jac, command, locked)
            else:
                qdot = qdot + np.zeros_like(q_live)
            q[rows] = q_live + period * qdot

    def _compiled_runs(
        self,
        record: _Recorder,
        inputs: _TickInputs,
        times: np.ndarray,
        first: np.ndarray,
        windows: _LockWindows,
        nominal: int,
        progress: Callable[[int, int], None] | None,
    ) -> None:
        """The runs of :meth:`_numpy_runs` with a nominal run, compiled, into ``record``.

        The nominal run first, from ``first`` (n,); then every other run from
        the first tick :math:`t_k \\ge t^*` of its failure, from the nominal
        run's posture at that tick (a failure after the end: never), in
        blocks of :data:`RUN_BLOCK` runs over threads
        (:func:`ftp.kernels.execute_kernel`, :func:`ftp.kernels.run_rows`).
        Longest runs first, dealt over the threads so that each gets about
        the same ticks.
        """
        batch = len(windows.start)
        ticks = len(times)
        law = self.resolution
        first_tick = np.searchsorted(times, windows.start, side="left").astype(np.int64)
        first_tick[nominal] = 0
        q_start = np.zeros((batch, self.robot.n))
        q_start[nominal] = first
        pull = inputs.reference is not None and law.nullspace_gain > 0
        n, m = self.robot.n, self.robot.m
        reference = inputs.reference if pull else None
        feed_forward = inputs.feed_forward if pull else None
        fixed: tuple[Any, ...] = (
            first_tick,
            q_start,
            np.ascontiguousarray(windows.joints, dtype=np.int64),
            np.ascontiguousarray(windows.start, dtype=np.float64),
            np.ascontiguousarray(windows.end, dtype=np.float64),
            np.ascontiguousarray(times, dtype=np.float64),
            np.ascontiguousarray(inputs.targets, dtype=np.float64),
            np.ascontiguousarray(inputs.task_velocity, dtype=np.float64).reshape(-1, m),
            np.zeros((0, n)) if reference is None else np.ascontiguousarray(reference),
            np.zeros((0, n)) if feed_forward is None else np.ascontiguousarray(feed_forward),
            pull,
            float(law.gain),
            float(law.nullspace_gain),
            *self.kmap.kernel_arguments,
            float(law.damping) ** 2,
            float(law.threshold) ** 2,
            record.postures,
            record.position_error,
            record.sigma_min,
            record.simulated,
        )
        kernels.execute_kernel(0, 1, np.array([nominal], dtype=np.int64), *fixed)
        live = (first_tick < ticks) & (np.arange(batch) != nominal)
        q_start[live] = record.postures[nominal, first_tick[live]]
        order = np.flatnonzero(live)
        order = order[np.argsort(first_tick[order], kind="stable")]  # longest first
        work = ticks - first_tick
        total = float(work[nominal] + work[order].sum())
        done = float(work[nominal])
        threads = kernels.thread_count()
        for begin in range(0, len(order), RUN_BLOCK):
            block = order[begin : begin + RUN_BLOCK]
            dealt = np.concatenate([block[i::threads] for i in range(threads)])
            kernels.run_rows(
                kernels.execute_kernel, len(dealt), dealt, *fixed, parallel_rows=PARALLEL_RUNS
            )
            done += float(work[block].sum())
            if progress is not None:
                progress(min(ticks - 1, int(ticks * done / total)), ticks)

    def nullspace_term(
        self,
        locked_jac: np.ndarray,
        q: np.ndarray,
        locked: np.ndarray,
        t: float,
        period: float,
        reference: JointReference | None,
        drive: NullSpaceDrive | None,
    ) -> np.ndarray:
        """:math:`(I - J^* J)(v + \\beta z)` (B, n), zero in runs with a locked joint.

        :math:`z` is ``drive(q)`` (and :math:`v = 0`), else
        :math:`\\operatorname{wrap}(\\theta_{ft}(t) - q)` with the reference's
        chord velocity :math:`v` over the coming ``period`` [s]; the term is
        zero without either, or with :math:`\\beta = 0`.
        """
        law = self.resolution
        if law.nullspace_gain <= 0 or (drive is None and reference is None):
            return np.zeros_like(q)
        if drive is not None:
            z = np.asarray(drive(q), dtype=float)
            if z.shape != q.shape:
                raise ShapeError("drive(q)", str(q.shape), z.shape)
            command = law.nullspace_gain * z
        else:
            assert reference is not None
            now = reference.at(t)
            feed_forward = (reference.at(t + period) - now) / period
            command = feed_forward + law.nullspace_gain * wrap(now - q)
        return _projected(law, locked_jac, command, locked)

    def task_velocity(self, t: float, period: float) -> np.ndarray:
        """Feed-forward :math:`\\dot p` over the coming period, in task coordinates.

        The chord velocity :math:`(p(t + T) - p(t)) / T` of the control period
        T: what the arm must move during the period to land on the next set
        point, exact at a polyline's corners where :math:`\\dot p` jumps.
        Orientation rates are zero (constant tool orientation).
        """
        velocity = np.zeros(self.robot.m)
        chord = np.asarray(self.path.position(t + period) - self.path.position(t))
        velocity[: len(chord)] = chord / period
        return velocity

    def _limits_and_collisions(
        self, postures: np.ndarray, which: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Joint limits held (N,) and collisions (N,) of the postures ``postures[which]``.

        Args:
            postures: Postures (M, n) [rad].
            which: Indices (N,) of the postures to check, in blocks of
                :data:`CHECK_BLOCK` (one coal batch each).
        """
        count = len(which)
        within = np.empty(count, dtype=bool)
        collision = np.zeros(count, dtype=bool)
        for first in range(0, count, CHECK_BLOCK):
            block = postures[which[first : first + CHECK_BLOCK]]
            within[first : first + len(block)] = self.robot.within_limits(block)
            if self.check_collisions:
                collision[first : first + len(block)] = self.robot.world.collisions_along(block)
        return within, collision


def _projected(
    law: DampedLeastSquares, locked_jac: np.ndarray, command: np.ndarray, locked: np.ndarray
) -> np.ndarray:
    """:math:`(I - J^* J)\\,c` (B, n) of the runs without a locked joint; zero in the others.

    While a joint is locked there is no null-space term (the planner's assumption).
    """
    free = ~np.any(locked, axis=1)
    term = np.zeros_like(command)
    if free.any():
        jac = locked_jac[free]
        projector = np.eye(command.shape[1]) - law.inverse(jac) @ jac
        term[free] = np.einsum("nij,nj->ni", projector, command[free])
    return term


class _TickInputs(NamedTuple):
    """What every control tick reads of the path and the reference, for all ticks at once.

    Each is the per-tick expression evaluated on the arrays of instants
    (elementwise: the same numbers as tick by tick).

    Attributes:
        targets: :math:`p(t_k)` (T, d) [m].
        task_velocity: :meth:`Executor.task_velocity` over each period (T - 1, m).
        reference: :math:`\\theta_{ft}(t_k)` (T, n) [rad], or ``None``.
        feed_forward: :math:`(\\theta_{ft}(t_k + T_k) - \\theta_{ft}(t_k)) / T_k`
            (T - 1, n) [rad/s], or ``None``.
    """

    targets: np.ndarray
    task_velocity: np.ndarray
    reference: np.ndarray | None
    feed_forward: np.ndarray | None

    @classmethod
    def of(
        cls, executor: Executor, times: np.ndarray, reference: JointReference | None
    ) -> _TickInputs:
        periods = times[1:] - times[:-1]
        ends = times[:-1] + periods
        path = executor.path
        targets = np.asarray(path.position(times))
        chord = np.asarray(path.position(ends)) - targets[:-1]
        velocity = np.zeros((len(periods), executor.robot.m))
        velocity[:, : chord.shape[1]] = chord / periods[:, None]
        if reference is None:
            return cls(targets, velocity, None, None)
        now = reference.at(times)
        feed_forward = (reference.at(ends) - now[:-1]) / periods[:, None]
        return cls(targets, velocity, now, feed_forward)


class _LockWindows(NamedTuple):
    """When each run's joint is locked: ``start <= t < end`` (inf: never / for good)."""

    joints: np.ndarray
    start: np.ndarray
    end: np.ndarray

    @classmethod
    def of(cls, failures: Sequence[Failure | None], joints: np.ndarray) -> _LockWindows:
        start = np.array([np.inf if f is None else f.time for f in failures])
        end = np.array(
            [np.inf if f is None or f.recovery_time is None else f.recovery_time for f in failures]
        )
        return cls(joints, start, end)

    def mask(self, rows: np.ndarray, t: float, n: int) -> np.ndarray:
        """Locked joints (R, n) of ``rows`` at time ``t``: :meth:`Failure.locked`."""
        active = (t >= self.start[rows]) & (t < self.end[rows])
        mask = np.zeros((len(rows), n), dtype=bool)
        at = np.flatnonzero(active)
        mask[at, self.joints[rows[at]]] = True
        return mask

    def active(self, times: np.ndarray) -> np.ndarray:
        """Whether each run's joint is locked at each instant (B, T)."""
        return (times >= self.start[:, None]) & (times < self.end[:, None])


class _Recorder:
    """Preallocated arrays an :class:`Executor` run writes into.

    Only the ticks a run is simulated (:attr:`simulated`) are stored during
    the run; :meth:`finish` adds the rest: the locked masks from the lock
    windows, the joint limits and the collisions of every simulated posture
    in a few large batches (they do not feed back into the motion), and the
    ticks a run waited for its failure, copied from the nominal run.
    """

    def __init__(self, batch: int, ticks: int, n: int, position_dim: int) -> None:
        self.position_dim = position_dim
        self.postures = np.zeros((batch, ticks, n))
        self.position_error = np.zeros((batch, ticks))
        self.sigma_min = np.zeros((batch, ticks))
        self.simulated = np.zeros((batch, ticks), dtype=bool)

    def store(
        self, tick: int, rows: np.ndarray, q: np.ndarray, err: np.ndarray, sigma: np.ndarray
    ) -> None:
        """Record the simulated ``rows`` at ``tick``."""
        self.postures[rows, tick] = q
        self.position_error[rows, tick] = np.linalg.norm(err[:, : self.position_dim], axis=1)
        self.sigma_min[rows, tick] = sigma

    def finish(
        self,
        times: np.ndarray,
        rate_hz: float,
        windows: _LockWindows,
        nominal: int | None,
        checks: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]],
    ) -> Execution:
        """The :class:`Execution`; runs that waited are the ``nominal`` row until they fail."""
        batch, ticks, n = self.postures.shape
        within = np.ones((batch, ticks), dtype=bool)
        collision = np.zeros((batch, ticks), dtype=bool)
        which = np.flatnonzero(self.simulated)  # (flat indices of the (run, tick) pairs)
        within.reshape(-1)[which], collision.reshape(-1)[which] = checks(
            self.postures.reshape(-1, n), which
        )
        if nominal is not None:
            fields = (self.postures, self.position_error, self.sigma_min, within, collision)
            # a run waits from tick 0 until it joins, then stays simulated: the ticks
            # it waited are a prefix, copied as one slice a run
            joined = np.where(self.simulated.any(axis=1), self.simulated.argmax(axis=1), ticks)
            if np.array_equal(self.simulated.sum(axis=1), ticks - joined):
                for b in np.flatnonzero(joined > 0):
                    for field in fields:
                        field[b, : joined[b]] = field[nominal, : joined[b]]
            else:  # (not a prefix: every waited tick on its own)
                waited = ~self.simulated
                for field in fields:
                    field[waited] = np.broadcast_to(field[nominal], field.shape)[waited]
        active = windows.active(times)
        locked = np.zeros((batch, ticks, n), dtype=bool)
        runs = np.flatnonzero(windows.joints >= 0)
        locked[runs, :, windows.joints[runs]] = active[runs]
        return Execution(
            times=times,
            postures=self.postures,
            position_error=self.position_error,
            sigma_min=self.sigma_min,
            within_limits=within,
            collision=collision,
            locked=locked,
            rate_hz=rate_hz,
        )
