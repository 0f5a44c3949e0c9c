"""``ftp compare``: every method on one task, judged by the same failure injection.

Methods: the global planner of this project, its best effort when no
fault-tolerant trajectory exists (:mod:`ftp.planner.best_effort`), and the
baselines of :mod:`ftp.baselines`. The shares tolerated are weighted by the
task's failure rates (equal by default). The pseudo-inverse and kfm baselines start from the
preimage posture of the first path point that is within the limits and
nearest the zero posture (a typical start without planning); the
bounding-box method picks its own start inside the box.

Every method is judged by the same failure injection as ``ftp verify``: by
default at the certification's instants
(:func:`~ftp.certification.certification_instants`: every planner step and two
between each pair), so that the planner's row gives the share ``ftp verify``
measures on the same trajectory.

Besides the shares tolerated, the table gives what the failures cost
(:class:`~ftp.execution.after_failure.AfterFailure`): the largest joint-velocity jump
at the failure instant over all runs of each method, and over its tolerated
runs the median extra joint-space path length after it and the smallest
singular value, obstacle clearance and joint-limit distance met after it. The
extra path is signed: the failed run's joint-space path length after
:math:`t^*` minus the unfailed run's over the same time,

.. math::

    \\int_{t^*}^{t_{end}} \\|\\dot\theta^b\\|\\,dt - \\int_{t^*}^{t_{end}} \\|\\dot\theta^0\\|\\,dt,

negative when the arm with a joint locked travels less in joint space than the
plan would have (the locked joint's motion is not made up one for one by the
others); the Markdown table says so under it (:data:`TABLE_NOTES`).
"""

from __future__ import annotations

import csv
import io
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..angles import wrap
from ..baselines import bounding_box, kfm_ascent, pseudo_inverse
from ..certification import certification_instants
from ..execution.verification import Verification, verify_trajectory
from ..pipeline import PlanOptions, run
from ..planner import Plan, PlanningProblem
from ..progress import Progress

__all__ = [
    "BEST_EFFORT",
    "PLANNER",
    "MethodResult",
    "TABLE_NOTES",
    "compare",
    "comparison_csv",
    "comparison_markdown",
    "typical_start",
]

#: The rows of this project's planner and of its best effort.
PLANNER, BEST_EFFORT = "global planner (ftp)", "best effort (ftp)"


@dataclass
class MethodResult:
    """One method's trajectory and its verification.

    Attributes:
        method: Method name.
        trajectory: Joint trajectory (P, n) [rad], or ``None`` (no plan).
        verification: Its failure-injection result, or ``None``.
        elapsed_s: Time to make the trajectory [s].
        rates: The joints' failure rates (n,), or ``None`` for equal ones.
    """

    method: str
    trajectory: np.ndarray | None
    verification: Verification | None
    elapsed_s: float
    rates: np.ndarray | None = None

    @property
    def tolerated_fraction(self) -> float:
        """Share of failures tolerated, rate-weighted (0 without a trajectory).

        :meth:`~ftp.execution.verification.Verification.tolerated_share`.
        """
        v = self.verification
        return v.tolerated_share(self.rates) if v is not None else 0.0

    def per_joint(self) -> list[float]:
        """Share tolerated per joint (:meth:`Verification.per_joint_share`)."""
        v = self.verification
        return [] if v is None else [float(x) for x in v.per_joint_share()]


def typical_start(result: Plan) -> np.ndarray:
    """The first preimage's posture within the limits nearest the zero posture."""
    robot = result.problem.robot
    postures = result.sets[0].preimage.postures
    distance = np.linalg.norm(wrap(postures), axis=1)
    distance[~robot.within_limits(postures)] = np.inf
    return np.asarray(postures[int(np.argmin(distance))])


def compare(
    problem: PlanningProblem,
    progress: Progress | None = None,
    planned: Plan | None = None,
    failure_times: np.ndarray | None = None,
) -> list[MethodResult]:
    """Run and verify every method on one problem.

    Args:
        problem: The task and its robot.
        progress: Called as ``progress("methods", done, total)``.
        planned: The planner's plan of ``problem`` (with its best effort),
            or ``None`` to plan it here by the pipeline, with a best effort and
            without certification (:func:`ftp.pipeline.run`).
        failure_times: Failure instants [s] for every method; by default
            ``ftp verify``'s, :func:`~ftp.certification.certification_instants`
            of the trajectory's step times (every planner step and two between
            each pair).

    Returns:
        The planner's row (its candidate, verified here), then, when it found none,
        its best effort's, then each baseline's.
    """
    rates = problem.failure_rates
    if planned is None:
        planned = run(problem, PlanOptions(certify=False, best_effort=True)).plan
    elapsed = planned.elapsed_s
    start = typical_start(planned)
    makers: list[tuple[str, Callable[[], np.ndarray]]] = [
        ("pseudo-inverse", lambda: pseudo_inverse(problem, start)),
        ("kfm ascent", lambda: kfm_ascent(problem, start)),
        ("bounding boxes", lambda: bounding_box(problem).trajectory),
    ]
    results = []
    planned_instants = (
        certification_instants(planned.times) if failure_times is None else failure_times
    )
    instants = certification_instants(problem.times) if failure_times is None else failure_times
    if planned.found:  # a candidate: not certified here, verified as the baselines are
        assert planned.trajectory is not None
        check = verify_trajectory(problem, planned.times, planned.trajectory, planned_instants)
        results.append(MethodResult(PLANNER, planned.trajectory, check, elapsed, rates))
    else:
        results.append(MethodResult(PLANNER, None, None, elapsed, rates))
        if planned.trajectory is not None:  # the best effort
            check = verify_trajectory(problem, planned.times, planned.trajectory, planned_instants)
            results.append(MethodResult(BEST_EFFORT, planned.trajectory, check, elapsed, rates))
    for i, (name, make) in enumerate(makers):
        if progress is not None:
            progress("methods", i + 1, len(makers) + 1)
        clock = time.perf_counter()
        trajectory = make()
        elapsed = time.perf_counter() - clock
        verdict = verify_trajectory(problem, problem.times, trajectory, instants)
        results.append(MethodResult(name, trajectory, verdict, elapsed, rates))
    if progress is not None:
        progress("methods", len(makers) + 1, len(makers) + 1)
    return results


def _after_failure_cells(v: Verification | None) -> list[str]:
    """The after-failure columns of one method (see :func:`_header`).

    The largest velocity jump [rad/s] over all its runs; over its tolerated
    runs only (a run that lost the path has no meaningful margins: it is
    counted as not tolerated already), the median extra path length [rad]
    and the smallest sigma_min [m/rad], clearance [m] and joint-limit
    distance [deg] after the failure. ``-`` without a verification or
    without a tolerated run, ``inf`` without obstacles.
    """
    a = None if v is None else v.after_failure
    if v is None or a is None or a.velocity_jump.size == 0:
        return ["-"] * 5
    ok = v.tolerated
    if not ok.any():
        return [f"{a.velocity_jump.max():.3g}", *["-"] * 4]
    return [
        f"{a.velocity_jump.max():.3g}",
        f"{np.median(a.extra_path[ok]):.3g}",
        f"{a.sigma_min[ok].min():.3g}",
        f"{a.clearance[ok].min():.3g}",
        f"{np.rad2deg(a.limit_distance[ok].min()):.3g}",
    ]


def _rows(results: list[MethodResult], joint_names: list[str]) -> list[list[str]]:
    rows = []
    for r in results:
        v = r.verification
        rows.append(
            [
                r.method,
                f"{100 * r.tolerated_fraction:.1f}",
                *(f"{100 * x:.0f}" for x in (r.per_joint() or [0.0] * len(joint_names))),
                "-" if v is None else f"{v.max_error:.2e}",
                "-" if v is None else ("yes" if v.nominal_event is None else v.nominal_event.kind),
                *_after_failure_cells(v),
                f"{r.elapsed_s:.2f}",
            ]
        )
    return rows


def _header(joint_names: list[str]) -> list[str]:
    return [
        "method",
        "tolerated [%]",
        *(f"{name} [%]" for name in joint_names),
        "max position error [m]",
        "limits and obstacles hold without failure",
        "max velocity jump [rad/s]",
        "median extra path (tolerated) [rad]",
        "min sigma_min after failure (tolerated) [m/rad]",
        "min clearance after failure (tolerated) [m]",
        "min limit distance after failure (tolerated) [deg]",
        "time to make [s]",
    ]


#: What the Markdown table says under it: the instants, and the sign of the extra path.
TABLE_NOTES = (
    "Failures injected at {instants} instants per joint ({how}), for every method alike. "
    "Median extra path: the joint-space path length [rad] after the failure minus the "
    "unfailed run's over the same time; negative when the arm, one joint locked, travels "
    "less than the plan would have."
)


def comparison_markdown(results: list[MethodResult], joint_names: list[str]) -> str:
    """The comparison table as Markdown, with :data:`TABLE_NOTES` under it."""
    header = _header(joint_names)
    lines = ["| " + " | ".join(header) + " |", "|" + " --- |" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in _rows(results, joint_names)]
    checked = [r.verification for r in results if r.verification is not None]
    if checked and checked[0].reference is not None:
        instants = checked[0].failure_times
        steps = certification_instants(checked[0].reference.times)
        as_verify = instants.shape == steps.shape and np.allclose(instants, steps)
        how = (
            "as ftp verify: every planner step and two between each pair" if as_verify else "given"
        )
        lines += ["", TABLE_NOTES.format(instants=len(instants), how=how)]
    return "\n".join(lines) + "\n"


def comparison_csv(results: list[MethodResult], joint_names: list[str]) -> str:
    """The comparison table as CSV."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(_header(joint_names))
    writer.writerows(_rows(results, joint_names))
    return buf.getvalue()
