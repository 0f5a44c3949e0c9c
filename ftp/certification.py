"""Certified plans: a trajectory is called fault tolerant only after failure injection.

The planner decides membership in the tolerant sets at its samples: the path
steps, the preimage samples, ``substeps`` points of each alternate
trajectory. The executor runs between them, at the control rate, and there a
reduced arm's :math:`\\sigma_{min}` can dip under its floor, a joint can
cross its limit or a link touch an obstacle. So :func:`certify` plans, then
injects every single-joint failure at every planner step and at
``instants_per_step - 1`` instants between each pair of steps (the eq. (8)
executor checks limits, collisions, :math:`\\sigma_{min}` and tracking at every
control tick, so every alternate trajectory is checked between the path
steps too), and when some failure is not tolerated it repairs and plans
again, a bounded number of rounds:

- a singularity event raises the planner's :math:`\\sigma_{min}` floor
  (:class:`~ftp.planner.Margins`: S then keeps a distance from the floor the
  verification applies);
- a joint-limit event moves S's limits inward by 2° more;
- a tracking or collision event, or any event after a first repair,
  refines the alternate trajectories (``substeps`` doubled) and the
  preimages (spacing times 0.7; the sampled method's ``samples`` times 1.5).

The resolution law is never changed, so planner and executor keep one law.
The verdicts: *certified* (the trajectory passed: the plan's
``fault_tolerant`` is true), *not certified* (a candidate was found and no
round passed: the best one is kept, ``found`` true and ``fault_tolerant``
false), or *none* (the planner found no candidate).
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from .exceptions import FtpError
from .execution.velocity import check_duration
from .execution.verification import verify_trajectory
from .planner import (
    Certificate,
    CertificationRound,
    Plan,
    PlanningProblem,
    PlanObserver,
    solve,
)
from .planner.structure import Structure, check_structure
from .progress import Progress

__all__ = ["certify", "certification_instants", "refuse_too_fast"]

#: Rounds of plan-and-inject before a trajectory is reported not certified.
MAX_ROUNDS = 3
#: Failure instants per planner step interval: the step and two between.
INSTANTS_PER_STEP = 3


def certification_instants(times: np.ndarray, per_step: int = INSTANTS_PER_STEP) -> np.ndarray:
    """Failure instants: every planner step and ``per_step - 1`` evenly between each pair [s].

    Args:
        times: Planner step times (P,) [s], increasing.
        per_step: Instants per interval (>= 1).

    Returns:
        Instants ``((P - 1) per_step + 1,)`` [s], the steps among them.
    """
    times = np.asarray(times, dtype=float)
    fractions = np.arange(per_step) / per_step
    inner = (times[:-1, None] + fractions[None, :] * np.diff(times)[:, None]).ravel()
    return np.append(inner, times[-1])


def _repaired(problem: PlanningProblem, kinds: tuple[str, ...], repeated: bool) -> PlanningProblem:
    """The next round's problem: stricter margins or a finer resolution, by what failed.

    Args:
        problem: The problem of the round that failed.
        kinds: Kinds of its offending events.
        repeated: Whether a repair was tried already: margins alone did not
            do, so the resolution is refined as well (the planner's samples
            then follow the executor's motion more closely).
    """
    margins, settings = problem.margins, problem.settings
    if "singularity" in kinds:
        margins = replace(margins, sigma_factor=margins.sigma_factor * 1.5)
    if "joint_limit" in kinds:
        margins = replace(margins, limit_rad=margins.limit_rad + float(np.deg2rad(2.0)))
    if repeated or "tracking" in kinds or "collision" in kinds or not kinds:
        settings = settings.updated(
            substeps=settings.substeps * 2,
            spacing_deg=settings.spacing_deg * 0.7,
            samples=int(settings.samples * 1.5),  # the sampled method's N
        )
    return problem.refined(settings, margins)


def certify(
    problem: PlanningProblem,
    progress: Progress | None = None,
    viewer: PlanObserver | None = None,
    max_rounds: int = MAX_ROUNDS,
    instants_per_step: int = INSTANTS_PER_STEP,
    best_effort: bool = False,
    structure: Structure | None = None,
    refine: bool = True,
) -> Plan:
    """Plan, inject every single-joint failure, and repair until the trajectory passes.

    Every round's trajectory is judged by the same failure injection, with
    the task's own floors and tolerances (``problem``'s, never the round's
    margins).

    Args:
        problem: The built problem.
        progress: Called as ``progress(phase, done, total)``.
        viewer: Shown the first round's sweep, then the plan kept.
        max_rounds: Rounds at most (>= 1).
        instants_per_step: Failure instants per planner step interval.
        best_effort: When no candidate is found, return the
            most tolerant one (:func:`~ftp.planner.solve`'s ``best_effort``;
            it is not certified: there is nothing to certify it for).
        structure: The structural check of ``problem.robot``, already done
            (:func:`ftp.planner.structure.check_structure`); done here, once for
            every round, when ``None``.
        refine: Re-check a first round's "none" at a refined resolution
            (:func:`~ftp.planner.solve`'s ``refine``); without it the
            verdict says none was found at this resolution.

    Returns:
        The plan with its :class:`~ftp.planner.Certificate`: the first
        passing round's, else the round that tolerated the most failures,
        else (no candidate in the first round) the planner's
        verdict.

    Raises:
        FtpError: If ``max_rounds`` or ``instants_per_step`` is below 1.
    """
    if max_rounds < 1 or instants_per_step < 1:
        raise FtpError(
            f"certify needs max_rounds >= 1 and instants_per_step >= 1 "
            f"(got {max_rounds} and {instants_per_step})"
        )
    instants = certification_instants(problem.times, instants_per_step)
    structure = check_structure(problem.robot) if structure is None else structure  # once
    rounds: list[CertificationRound] = []
    plans: list[Plan] = []
    current = problem
    for index in range(max_rounds):
        clock = time.perf_counter()
        first = index == 0  # a later round that finds nothing ends the rounds: no re-check
        result = solve(
            current,
            progress,
            viewer if first else None,
            refine=first and refine,
            best_effort=best_effort and first,
            structure=structure,
        )
        current = result.problem  # a refined re-check may have made the plan at finer settings
        spacing, substeps = current.settings.spacing_deg, current.settings.substeps
        if not result.found:
            elapsed = time.perf_counter() - clock
            rounds.append(
                CertificationRound(current.margins, spacing, substeps, False, elapsed_s=elapsed)
            )
            if index == 0:
                certificate = _certificate(rounds, instants, instants_per_step, 0, False)
                return replace(result, certificate=certificate)
            break
        trajectory = result.trajectory
        assert trajectory is not None  # a candidate has one
        refuse_too_fast(current, result.times, trajectory)
        check = verify_trajectory(problem, result.times, trajectory, instants, None, progress)
        kinds = check.event_kinds
        rounds.append(
            CertificationRound(
                current.margins,
                spacing,
                substeps,
                found=True,
                injected=int(check.tolerated.size),
                tolerated=int(check.tolerated.sum()),
                nominal_ok=check.nominal_event is None,
                kinds=kinds,
                first_events=tuple(check.event_lines(5)),
                elapsed_s=time.perf_counter() - clock,
            )
        )
        plans.append(result)
        if rounds[-1].passed:
            break
        current = _repaired(current, kinds, repeated=index > 0)
    passed = [i for i, r in enumerate(rounds) if r.passed]
    tried = [i for i, r in enumerate(rounds) if r.found]
    best = max(tried, key=lambda i: (rounds[i].nominal_ok, rounds[i].tolerated))
    chosen = passed[0] if passed else best
    certificate = _certificate(rounds, instants, instants_per_step, chosen, bool(passed))
    final = replace(plans[tried.index(chosen)], certificate=certificate)
    if viewer is not None and chosen != 0:
        viewer.show_plan(final)
    return final


def _certificate(
    rounds: list[CertificationRound],
    instants: np.ndarray,
    per_step: int,
    chosen: int,
    certified: bool,
) -> Certificate:
    return Certificate(
        certified=certified,
        rounds=tuple(rounds),
        instants=len(instants),
        instants_per_step=per_step,
        chosen_round=chosen,
    )


def refuse_too_fast(problem: PlanningProblem, times: np.ndarray, trajectory: np.ndarray) -> None:
    """Refuse, before failure injection, a trajectory the task's duration makes too fast.

    The velocity limits are part of S, and the planned trajectory's chord
    velocities :math:`|\\Delta\\theta| / \\Delta t` are known only once it is
    found: a task whose duration is too short for them is refused here, with
    the shortest duration for this trajectory
    (:func:`~ftp.execution.velocity.check_duration`); so is one too short for
    the acceleration limits (the trajectory's second differences), when the
    task sets them.

    Raises:
        DurationTooShort: If some chord velocity exceeds its joint's limit,
            or some second difference its acceleration limit.
    """
    robot = problem.robot
    check_duration(
        times, trajectory, robot.velocity_limit, robot.joint_names, robot.acceleration_limit
    )
