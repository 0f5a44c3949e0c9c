"""Failure injection: proof by simulation that a trajectory is fault tolerant.

For every joint j and every failure instant :math:`t^*` (by default each
planner step), the eq. (8) executor runs the trajectory with joint j locked
from :math:`t^*` on. A failure is *tolerated* when, over the whole run, the
end-effector position error stays under the tolerance, no joint limit is
crossed, no link touches an obstacle, the smallest singular value of the
active task Jacobian stays above the planner's singularity margin and no
joint moves faster than its velocity limit (:mod:`ftp.execution.velocity`) or, when
the task sets acceleration limits, accelerates beyond them (the tick at which the
joint locks excepted: :mod:`ftp.execution.acceleration`). One run
without any failure (the nominal run) is checked the same way.

Beyond the verdict, :class:`~ftp.execution.after_failure.AfterFailure`
records what each failure costs: the joint-velocity jump at the failure
instant, the extra joint-space path length, and the smallest margins
(singular value, obstacle clearance, joint-limit distance) met after it.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..exceptions import FtpError, ShapeError
from ..planner.problem import PlanningProblem
from ..progress import Progress
from ..settings import ControllerSettings
from .acceleration import AccelerationMaxima
from .after_failure import CLEARANCE_INSTANTS, AfterFailure
from .control import Execution, Executor, Failure, JointReference
from .events import Event, first_event, first_events, limits_detail
from .maxima import run_maxima
from .resolution import DampedLeastSquares
from .velocity import VelocityMaxima

__all__ = [
    "Event",
    "first_event",
    "limits_detail",
    "Verification",
    "verify",
    "verify_trajectory",
]


@dataclass
class Verification:
    """Outcome of injecting every single-joint failure.

    Attributes:
        task_name: The task.
        joint_names: Joint names (n,).
        failure_times: Failure instants (F,) [s].
        tolerated: Verdict per (joint, instant), (n, F).
        max_position_error: Largest position error per (joint, instant) (n, F) [m].
        events: A mapping (a ``dict``, not a list): ``(j, f)`` -> the first
            offending :class:`Event` of the run with joint ``j`` (index in
            ``joint_names``) failing at ``failure_times[f]``, for each failure
            not tolerated, in joint then instant order; a tolerated failure
            has no entry (``events.get((j, f))`` is ``None``).
            :meth:`event_lines` gives them as sentences.
        nominal_error: Largest position error of the run without failure [m].
        nominal_event: First offending event of that run, or ``None``.
        rate_hz: Control rate [Hz].
        tolerance: Position tolerance [m].
        times: Control instants (T,) [s].
        error_curves: Position error over time (n, F, T) [m] (for figures).
        nominal: The record of the run without failure.
        elapsed_s: Wall time [s].
        reference: The trajectory that was executed, as a reference.
        after_failure: What each failure costs (velocity jump, extra path,
            margins after it), or ``None`` when not computed.
        velocity: The largest :math:`|\\dot\\theta| / v` per joint, nominal
            and after failure, or ``None`` when not computed.
        acceleration: The largest :math:`|\\ddot\\theta| / a` per joint, nominal
            and after failure, and the velocity steps at the locks, or
            ``None`` when no joint has an acceleration limit (or not computed).
    """

    task_name: str
    joint_names: list[str]
    failure_times: np.ndarray
    tolerated: np.ndarray
    max_position_error: np.ndarray
    events: dict[tuple[int, int], Event]
    nominal_error: float
    nominal_event: Event | None
    rate_hz: float
    tolerance: float
    times: np.ndarray
    error_curves: np.ndarray
    nominal: Execution
    elapsed_s: float = 0.0
    reference: JointReference | None = field(default=None, repr=False)
    after_failure: AfterFailure | None = field(default=None, repr=False)
    velocity: VelocityMaxima | None = field(default=None, repr=False)
    acceleration: AccelerationMaxima | None = field(default=None, repr=False)

    @property
    def all_tolerated(self) -> bool:
        """Whether the nominal run and every injected failure passed."""
        return bool(self.nominal_event is None and self.tolerated.all())

    def per_joint_share(self) -> np.ndarray:
        r"""Share of each joint's failure instants tolerated (n,), trapezoid-weighted in time.

        :math:`\sum_f w_f [\text{tolerated}_{j f}]` with the trapezoid weights
        :math:`w_f` of the failure instants
        (:func:`~ftp.planner.best_effort.step_weights`): the share of failures
        at an instant uniform in time, as the best effort predicts it.
        """
        from ..planner.best_effort import step_weights

        return np.asarray(self.tolerated @ step_weights(self.failure_times))

    def tolerated_share(self, rates: np.ndarray | None = None) -> float:
        r"""Share of failures tolerated, weighted by the joints' failure rates.

        :math:`\sum_j \lambda_j s_j / \sum_j \lambda_j` with :math:`s_j` of
        :meth:`per_joint_share`; equal rates when ``None``.

        Args:
            rates: Failure rates (n,), or ``None`` for equal ones.
        """
        n = len(self.joint_names)
        weights = np.ones(n) if rates is None else np.asarray(rates, dtype=float)
        return float(weights @ self.per_joint_share() / weights.sum())

    def share_summary(self, rates: np.ndarray | None = None) -> dict[str, Any]:
        """``verify.json``'s ``tolerated_share``: overall (rate-weighted), per joint, the rates."""
        n = len(self.joint_names)
        weights = np.full(n, 1.0 / n) if rates is None else np.asarray(rates) / np.sum(rates)
        per_joint = self.per_joint_share()
        return {
            "overall": round(self.tolerated_share(weights), 6),
            "per_joint": {
                name: round(float(x), 6)
                for name, x in zip(self.joint_names, per_joint, strict=True)
            },
            "failure_rates": {
                name: round(float(x), 6) for name, x in zip(self.joint_names, weights, strict=True)
            },
            "weights": "trapezoid rule over the failure instants (an instant uniform in time)",
        }

    @property
    def max_error(self) -> float:
        """Largest position error over all runs [m]."""
        return float(max(self.nominal_error, self.max_position_error.max(initial=0.0)))

    @property
    def event_kinds(self) -> tuple[str, ...]:
        """Kinds of the offending events (nominal run included), sorted."""
        kinds = {e.kind for e in self.events.values()}
        if self.nominal_event is not None:
            kinds.add(self.nominal_event.kind)
        return tuple(sorted(kinds))

    def event_lines(self, limit: int | None = None) -> list[str]:
        """The offending events as sentences, joints by name, the nominal run's first.

        Args:
            limit: At most this many lines; all when ``None``.
        """
        lines = []
        if self.nominal_event is not None:
            e = self.nominal_event
            lines.append(f"without any failure: t = {e.time:.3f} s: {e.kind}: {e.detail}")
        for (j, f), e in self.events.items():
            if limit is not None and len(lines) >= limit:
                break
            lines.append(
                f"{self.joint_names[j]} failing at t* = {self.failure_times[f]:.3f} s: "
                f"t = {e.time:.3f} s: {e.kind}: {e.detail}"
            )
        return lines[:limit]

    def summary(self) -> dict[str, Any]:
        """JSON-ready summary (``verify.json``).

        With :attr:`after_failure`, an ``"after_failure"`` entry holds its
        :meth:`AfterFailure.summary` and each entry of ``"not_tolerated"``
        its run's numbers.
        """
        after = self.after_failure
        failures = [
            {
                "joint": self.joint_names[j],
                "time": round(float(self.failure_times[f]), 6),
                "max_position_error": float(self.max_position_error[j, f]),
                "first_event": event.__dict__,
                **({} if after is None else after.run_numbers(j, f)),
            }
            for j in range(len(self.joint_names))
            for f in range(len(self.failure_times))
            for event in [self.events.get((j, f))]
            if event is not None
        ]
        return {
            "task": self.task_name,
            "all_tolerated": self.all_tolerated,
            "rate_hz": self.rate_hz,
            "position_tolerance_m": self.tolerance,
            "max_position_error_m": self.max_error,
            "nominal": {
                "max_position_error": self.nominal_error,
                "first_event": None if self.nominal_event is None else self.nominal_event.__dict__,
            },
            "failure_times": [round(float(t), 6) for t in self.failure_times],
            "per_joint": {
                name: {
                    "tolerated": int(self.tolerated[j].sum()),
                    "injected": int(self.tolerated.shape[1]),
                    "max_position_error": float(self.max_position_error[j].max(initial=0.0)),
                }
                for j, name in enumerate(self.joint_names)
            },
            "not_tolerated": failures,
            "after_failure": None
            if after is None
            else after.summary(self.joint_names, self.failure_times, self.tolerated),
            "velocity": None if self.velocity is None else self.velocity.summary(self.joint_names),
            "acceleration": None
            if self.acceleration is None
            else self.acceleration.summary(self.joint_names),
            "elapsed_s": round(self.elapsed_s, 3),
        }


def verify_trajectory(
    problem: PlanningProblem,
    times: np.ndarray,
    trajectory: np.ndarray,
    failure_times: np.ndarray | None = None,
    controller: ControllerSettings | None = None,
    progress: Progress | None = None,
    clearance_instants: int = CLEARANCE_INSTANTS,
) -> Verification:
    """Inject every single-joint failure into the execution of a trajectory.

    Args:
        problem: The task and its robot (path, obstacles, settings).
        times: Times (P,) of the trajectory's samples [s].
        trajectory: Joint trajectory :math:`\\theta_{ft}` (P, n) [rad].
        failure_times: Failure instants [s]; ``times`` by default.
        controller: Executor settings; the task's by default.
        progress: Called as ``progress("verify", done, total)``.
        clearance_instants: Most planner step instants at which
            :class:`AfterFailure` measures the obstacle clearance (``len(times)``:
            every step).

    Returns:
        The :class:`Verification`.

    Raises:
        ShapeError: If the trajectory or the failure instants have the wrong shape.
        FtpError: If the control rate is below one period per trajectory step.
    """
    import time

    clock = time.perf_counter()
    task, robot = problem.task, problem.robot
    controller = controller or task.controller
    trajectory = np.asarray(trajectory, dtype=float)
    if trajectory.shape != (len(times), robot.n):
        raise ShapeError("trajectory", f"({len(times)}, {robot.n})", trajectory.shape)
    instants = np.asarray(times if failure_times is None else failure_times, dtype=float)
    if instants.ndim != 1 or len(instants) == 0:
        raise ShapeError("failure_times", "(F,) with F >= 1", instants.shape)
    slowest = (len(times) - 1) / task.duration  # one control period per trajectory step
    if not controller.rate_hz >= slowest:
        raise FtpError(
            f"rate_hz {controller.rate_hz:g} is too low to follow this path: at least "
            f"{slowest:g} Hz (one control period per trajectory step)"
        )
    law = DampedLeastSquares.from_settings(task.settings, controller)
    executor = Executor(robot, task.path, law, controller.rate_hz)
    failures: list[Failure | None] = [None]
    failures += [Failure(j, float(t)) for j in range(robot.n) for t in instants]

    def ticked(done: int, total: int) -> None:
        if progress is not None:
            progress("verify", done, total)

    reference = JointReference(times, trajectory)
    run = executor.run(reference, failures, progress=ticked)
    sigma_min = task.settings.sigma_min
    events: dict[tuple[int, int], Event] = {}
    tolerated = np.ones((robot.n, len(instants)), dtype=bool)
    found = first_events(run, controller.position_tolerance, sigma_min, robot)
    for b in range(1, len(failures)):
        event = found[b]
        if event is not None:
            j, f = divmod(b - 1, len(instants))
            events[(j, f)] = event
            tolerated[j, f] = False
    accelerating = bool(np.isfinite(robot.acceleration_limit).any())
    maxima = run_maxima(
        run, robot.velocity_limit, robot.acceleration_limit if accelerating else None
    )
    after = AfterFailure.of(
        run, robot, np.asarray(times, dtype=float), (robot.n, len(instants)), clearance_instants
    )
    nominal = replace(
        run,
        postures=run.postures[:1],
        position_error=run.position_error[:1],
        sigma_min=run.sigma_min[:1],
        within_limits=run.within_limits[:1],
        collision=run.collision[:1],
        locked=run.locked[:1],
    )
    return Verification(
        task_name=task.name,
        joint_names=list(robot.joint_names),
        failure_times=instants,
        tolerated=tolerated,
        max_position_error=run.max_position_error[1:].reshape(robot.n, len(instants)),
        events=events,
        nominal_error=float(run.max_position_error[0]),
        nominal_event=found[0],
        rate_hz=controller.rate_hz,
        tolerance=controller.position_tolerance,
        times=run.times,
        error_curves=run.position_error[1:].reshape(robot.n, len(instants), -1),
        nominal=nominal,
        elapsed_s=time.perf_counter() - clock,
        reference=reference,
        after_failure=after,
        velocity=VelocityMaxima.of(run, robot.velocity_limit, maxima=maxima),
        acceleration=AccelerationMaxima.of(run, robot.acceleration_limit, maxima=maxima)
        if accelerating
        else None,
    )


def verify(
    plan: Any,
    failure_times: np.ndarray | None = None,
    controller: ControllerSettings | None = None,
    progress: Progress | None = None,
) -> Verification:
    """Verify a :class:`~ftp.Plan` (or a :class:`~ftp.results.SavedPlan`).

    Raises:
        FtpError: If the plan has no trajectory (planning found none).
    """
    if plan.trajectory is None:
        raise FtpError("this plan has no fault-tolerant trajectory to verify")
    return verify_trajectory(
        plan.problem, plan.times, plan.trajectory, failure_times, controller, progress
    )
