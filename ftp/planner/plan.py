"""The planner's result, :class:`Plan`, and :func:`solve`, which makes it from a problem.

The front door that also certifies the result is :func:`ftp.plan`
(:mod:`ftp.certification`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, Protocol

import networkx as nx
import numpy as np

from ..angles import wrap
from ..exceptions import FtpError
from ..progress import Progress
from ..settings import ControllerSettings, PlannerSettings
from ..task import Task
from .best_effort import BestEffort, most_tolerant
from .causes import explain
from .certificate import Certificate
from .graph import closest_intersection, diagnose, region_graph
from .problem import PlanningProblem, unreached_none_reason
from .regions import Region, find_regions
from .sampled import is_sampled, sample_preimages, sampled_none_reason, sweep_sampled
from .start import StartRegion, search_from_start, start_summary
from .structure import Structure, check_structure
from .sweep import StepCallback, StepSets, compute_preimages, sweep_tolerant_sets
from .trajectory import select_trajectory, smooth_on_mesh
from .verdict import Blocking, Recheck, StructuralLoss

if TYPE_CHECKING:
    from ..execution.recovery import Recovery

__all__ = [
    "Plan",
    "PlanObserver",
    "REFINEMENT",
    "refined_settings",
    "solve",
    "structurally_intolerable",
]


@dataclass
class Plan:
    """Result of planning one task.

    Attributes:
        task_name: Name of the task.
        joint_names: Joint names in model order.
        times: Step times ``t_k`` (P,) [s].
        targets: Path points ``p_k`` (P, d) [m].
        found: Whether the planner found a candidate: a trajectory in A at
            every step whose regions are linked step to step (the paper's
            fault-tolerant trajectory, as decided at the planner's samples).
            A candidate is called fault tolerant only once it passed failure
            injection (:attr:`fault_tolerant`).
        trajectory: The trajectory (P, n) [rad], or ``None``: the candidate,
            or, when there is none and a best effort was asked for, the most
            tolerant one (``best_effort`` says what it tolerates).
        start: Where the task's start posture (``[task] start``) lies at
            step 0, its region being the one the region sequence begins in
            (:mod:`ftp.planner.start`), or ``None`` without one.
        sets: Preimage, S and F_j per step (Part 1).
        regions: Regions of A per step.
        graph: Region connectivity graph (nodes ``(k, i)``).
        region_path: The region sequence used, or ``None``.
        blocking: Why planning failed, or ``None``.
        timings: Wall time of each phase [s].
        alternate_steps: Alternate trajectories traced (posture, joint, path
            step): those of a posture in S for that joint's failure whose next
            tolerant set is not empty (the others' values are 0 untraced).
        settings: Settings used.
        problem: The problem solved (the task as planned and its robot),
            so that the plan can be executed, verified and drawn without
            loading anything again.
        certificate: What failure injection found
            (:func:`ftp.certification.certify`), or ``None`` when the plan
            was not certified.
        refinements: The attempts made before the verdict, in order, when
            the first one found no candidate: per attempt the
            accuracy settings tried (``spacing_deg``, ``substeps``,
            ``correctors``), ``found``, ``elapsed_s`` and, where it
            found none, ``closest`` (:class:`~ftp.planner.verdict.Closest` as a
            dict). Empty when the first attempt found one.
        best_effort: When no candidate was found and
            :func:`solve` was asked for one, which failures the most tolerant
            trajectory (``trajectory``) is predicted to tolerate
            (:mod:`ftp.planner.best_effort`); else ``None``.
    """

    task_name: str
    joint_names: list[str]
    times: np.ndarray
    targets: np.ndarray
    found: bool
    trajectory: np.ndarray | None
    sets: list[StepSets]
    regions: list[list[Region]]
    graph: nx.DiGraph
    region_path: list[tuple[int, int]] | None
    blocking: Blocking | None
    problem: PlanningProblem = field(repr=False)
    timings: dict[str, float] = field(default_factory=dict)
    alternate_steps: int = 0
    settings: PlannerSettings = field(default_factory=PlannerSettings)
    certificate: Certificate | None = None
    refinements: list[dict[str, Any]] = field(default_factory=list)
    best_effort: BestEffort | None = None
    start: StartRegion | None = None

    @property
    def certified(self) -> bool:
        """Whether the trajectory passed failure injection (never without a certificate)."""
        return self.certificate is not None and self.certificate.certified

    @property
    def fault_tolerant(self) -> bool:
        """Whether the plan holds a fault-tolerant trajectory: a candidate that passed injection.

        :func:`solve` alone never certifies, so its plans are candidates
        (:attr:`found`) and not fault tolerant; :func:`ftp.plan` certifies.
        """
        return bool(self.found and self.certified)

    @property
    def verdict(self) -> str:
        """``"certified"``, ``"not certified"`` (a candidate) or ``"none"`` (no candidate)."""
        if not self.found:
            return "none"
        return "certified" if self.certified else "not certified"

    @property
    def task(self) -> Task:
        """The task as planned (steps and settings filled in)."""
        return self.problem.task

    @property
    def regions_per_step(self) -> list[int]:
        """Number of disjoint regions of A at each step."""
        return [len(r) for r in self.regions]

    @property
    def elapsed_s(self) -> float:
        """Total planning wall time [s]."""
        return float(sum(self.timings.values()))

    def recovery(
        self, joint: int | str, t: float, controller: ControllerSettings | None = None
    ) -> Recovery:
        """The executor's run with ``joint`` locking at ``t`` [s] (``ftp verify``'s run for it).

        See :func:`ftp.execution.recovery.recover`.

        Args:
            joint: Index from 0 or URDF name.
            t: Failure instant [s].
            controller: Executor settings; the task's by default.

        Raises:
            FtpError: If the plan has no trajectory, the joint is unknown or
                ``t`` lies outside the path.
        """
        from ..execution.recovery import recover_planned

        if self.trajectory is None:
            raise FtpError("this plan has no trajectory to recover from")
        return recover_planned(self.problem, self.times, self.trajectory, joint, t, controller)

    def check(self, problem: PlanningProblem | None = None) -> list[str]:
        """Self-check the result; returns a list of problems (empty when sound).

        Checks that the trajectory has one posture per step, lies in A at every
        step (located on the step's preimage) and that consecutive regions of
        the sequence are linked in the graph; for a best effort, that every
        posture lies among the postures the arm may pass without a failure
        and in the tolerant sets of the joints it is predicted to tolerate.
        With ``problem`` it also checks that every posture maps onto its path
        point to 1e-6 m.
        """
        problems: list[str] = []
        traj = self.trajectory
        if traj is None:
            return [] if not self.found else ["a plan without a trajectory"]
        if not self.found and self.best_effort is None:
            return ["trajectory without a plan"]
        if traj.shape[0] != len(self.times):
            problems.append(f"trajectory has {traj.shape[0]} rows, expected {len(self.times)}")
            return problems
        spacing = float(np.deg2rad(self.settings.spacing_deg))
        if self.best_effort is not None:
            for k, sets in enumerate(self.sets):
                posture = wrap(traj[k : k + 1])
                if not sets.preimage.in_set(posture, sets.passable, spacing)[0]:
                    problems.append(f"step {k}: posture not passable without a failure")
                for j in np.flatnonzero(self.best_effort.tolerated[:, k]):
                    if not sets.preimage.in_set(posture, sets.tolerant[j], spacing)[0]:
                        problems.append(f"step {k}: posture not in F_j of {self.joint_names[j]}")
        else:
            assert self.region_path is not None
            for before, after in zip(self.region_path[:-1], self.region_path[1:]):
                if not self.graph.has_edge(before, after):
                    problems.append(f"regions {before} and {after} are not linked")
            for k, sets in enumerate(self.sets):
                if not sets.preimage.in_set(wrap(traj[k : k + 1]), sets.acceptable, spacing)[0]:
                    problems.append(f"step {k}: posture not in A")
        if problem is not None:
            for k in range(len(traj)):
                e, _ = problem.kmap.error_and_jacobian(
                    traj[k : k + 1], problem.targets[k], jacobian=False
                )
                if np.linalg.norm(e) > 1e-6:
                    problems.append(f"step {k}: tip is {np.linalg.norm(e):.2e} m off the path")
        return problems

    @property
    def method(self) -> str:
        """The method that planned: ``"exact"`` or ``"sampled"`` (``[planner] method``)."""
        return self.settings.method_for(self.problem.robot.r)

    def method_summary(self) -> dict[str, Any]:
        """``method``, and whether the verdict is ``complete``.

        Complete: the search covered the preimages at its resolution (the
        exact method, on joints whose whole range it searches:
        :attr:`~ftp.planner.problem.PlanningProblem.joints_beyond_the_window`)
        or the verdict is the structural proof; a sampled search is not
        complete (a "none" from it is "none found").
        """
        structural = not self.sets and self.blocking is not None
        whole = not self.problem.joints_beyond_the_window
        return {
            "method": self.method,
            "complete": (self.method == "exact" and whole) or structural,
        }

    def summary(self) -> dict[str, Any]:
        """JSON-ready summary (``summary.json``).

        ``found`` says whether the planner found a candidate, ``certified``
        whether it passed failure injection, and ``fault_tolerant`` is both
        (:attr:`fault_tolerant`). A ``summary.json`` written before
        ``found`` existed holds the planner's verdict as ``fault_tolerant``
        (:func:`ftp.results.summary.found_of` reads either). ``start`` is
        the task's start posture and its region at step 0
        (:func:`~ftp.planner.start.start_summary`), or ``None``.
        """
        tol_counts = np.zeros((len(self.joint_names), len(self.sets)), dtype=int)
        for k, s in enumerate(self.sets):
            tol_counts[:, k] = s.tolerant.sum(axis=1)
        out: dict[str, Any] = {
            "task": self.task_name,
            "found": bool(self.found),
            "fault_tolerant": self.fault_tolerant,
            "steps": len(self.times),
            "joints": list(self.joint_names),
            "regions_per_step": self.regions_per_step,
            "max_regions": max(self.regions_per_step) if self.regions_per_step else 0,
            "preimage_components_per_step": [s.preimage.n_components for s in self.sets],
            "preimage_samples_per_step": [s.preimage.size for s in self.sets],
            "acceptable_per_step": [int(s.acceptable.sum()) for s in self.sets],
            "tolerant_per_joint_step": {
                name: [int(x) for x in tol_counts[j]] for j, name in enumerate(self.joint_names)
            },
            "alternate_trajectory_steps": int(self.alternate_steps),
            "elapsed_s": round(self.elapsed_s, 4),
            "timings_s": {k: round(v, 4) for k, v in self.timings.items()},
            "settings": dict(self.settings.__dict__),
            **self.method_summary(),
            "certified": self.certified,
            "certification": None if self.certificate is None else self.certificate.summary(),
        }
        if self.blocking is not None:
            out["blocking"] = {
                "message": self.blocking.message,
                "joints": self.blocking.blocking_joints,
                "empty_steps": self.blocking.empty_steps,
                "furthest_step": self.blocking.furthest_step,
            }
            if self.blocking.closest is not None:
                out["blocking"]["closest"] = self.blocking.closest.as_dict()
            out["blocking"]["causes"] = [c.as_dict() for c in self.blocking.causes]
            out["blocking"]["not_rechecked"] = self.blocking.not_rechecked
        out["start"] = start_summary(self.problem.task.start, self.start)
        if self.refinements:
            out["refinements"] = list(self.refinements)
        if self.best_effort is not None:
            out["best_effort"] = True
            out.update(self.best_effort.summary())
        return out


def _exclusive_failures(sets: StepSets) -> np.ndarray:
    """Per joint (n,): samples that only that joint's failure makes unacceptable."""
    fails = ~sets.tolerant
    return np.asarray((fails & (fails.sum(axis=0) == 1)).sum(axis=1))


def _why_none(problem: PlanningProblem, sets: list[StepSets], graph: nx.DiGraph) -> Blocking:
    """Why the region graph has no sequence: the diagnosis, its closest miss and its causes."""
    names = problem.robot.joint_names
    blocking = diagnose(
        graph,
        np.array([s.acceptable.sum() for s in sets]),
        np.array([s.tolerant.sum(axis=1) for s in sets]).T,
        names,
        problem.times,
        np.array([_exclusive_failures(s) for s in sets]).T,
    )
    closest = closest_intersection([s.tolerant for s in sets], blocking, names)
    blocking = replace(blocking, closest=closest)  # explain examines the closest miss's steps
    causes = tuple(explain(problem, sets, blocking))
    remedies = {o.name: o.remedy(f"obstacle {o.name!r}") for o in problem.robot.world.obstacles}
    return replace(blocking, causes=causes, sigma_min=problem.settings.sigma_min, remedies=remedies)


class PlanObserver(Protocol):
    """What watches a plan being made (:class:`ftp.viz.viewer.Viewer` is one)."""

    def show_step(self, k: int, sets: StepSets) -> None:
        """Called as each step ``k`` is swept (from the last step back)."""

    def show_plan(self, plan: Plan) -> None:
        """Called once with the finished plan."""


#: How the re-check of a "none" verdict refines the accuracy settings: each
#: is multiplied by its factor (spacing halved, sub-steps and corrector cap
#: doubled).
REFINEMENT: dict[str, float] = {"spacing_deg": 0.5, "substeps": 2, "correctors": 2}
ACCURACY = tuple(REFINEMENT)


def refined_settings(settings: PlannerSettings) -> PlannerSettings:
    """The settings of the re-check: spacing halved, sub-steps, corrector cap and samples doubled.

    These settings only buy accuracy (the sampling of each preimage, the
    integration of the alternate trajectories, how far a landing may be
    corrected), so a verdict that is real survives them.
    """
    changes: dict[str, Any] = {"samples": settings.samples * 2}  # the sampled method's N
    for name, factor in REFINEMENT.items():
        value = getattr(settings, name)
        changes[name] = type(value)(value * factor)
    return settings.updated(**changes)


def _attempt(plan: Plan) -> dict[str, Any]:
    """One entry of :attr:`Plan.refinements`."""
    entry: dict[str, Any] = {name: getattr(plan.settings, name) for name in ACCURACY}
    entry["found"] = bool(plan.found)
    entry["elapsed_s"] = round(plan.elapsed_s, 3)
    if plan.blocking is not None and plan.blocking.closest is not None:
        entry["closest"] = plan.blocking.closest.as_dict()
    return entry


def _refine(
    problem: PlanningProblem,
    coarse: Plan,
    progress: Progress | None,
    best: bool,
    structure: Structure,
) -> Plan:
    """Re-plan ``problem`` at :func:`refined_settings` after ``coarse`` found nothing.

    Returns the refined plan when it found a candidate (its problem carries
    the refined settings, so executing and verifying it uses them), else
    ``coarse`` with the refinement's agreement and closest miss added to its
    blocking message; with ``best``, the refined plan with that message and
    its best effort (:func:`_with_best_effort`: its sets are the finer ones).
    Either way :attr:`Plan.refinements` lists both attempts.
    """
    settings = refined_settings(problem.settings)
    finer = problem.refined(settings)  # the same robot and margins
    relay: Progress | None = None
    if progress is not None:
        outer = progress
        relay = lambda phase, done, total: outer(f"{phase} (refined)", done, total)  # noqa: E731
    refined = solve(finer, relay, refine=False, structure=structure)  # the same robot
    attempts = [_attempt(coarse), _attempt(refined)]
    if refined.found:
        refined.refinements = attempts
        refined.timings = {"unrefined attempt": coarse.elapsed_s, **refined.timings}
        return refined
    assert coarse.blocking is not None and refined.blocking is not None
    tried = _accuracy(settings)
    if best:  # the refined plan's sets, reasons and closest miss, and a word on the first
        recheck = Recheck(tried, first=_accuracy(problem.settings))
        refined.blocking = replace(refined.blocking, recheck=recheck, not_rechecked=False)
        refined.refinements = attempts
        refined.timings = {"unrefined attempt": coarse.elapsed_s, **refined.timings}
        return _with_best_effort(refined)
    recheck = Recheck(tried, closest=refined.blocking.closest, times=refined.blocking.times)
    coarse.blocking = replace(coarse.blocking, recheck=recheck)
    coarse.refinements = attempts
    coarse.timings["refined attempt"] = refined.elapsed_s
    return coarse


def _accuracy(settings: PlannerSettings) -> dict[str, float]:
    """The accuracy settings (:data:`REFINEMENT`'s names) and their values."""
    return {name: getattr(settings, name) for name in ACCURACY}


def _with_best_effort(plan: Plan) -> Plan:
    """``plan`` (which found no candidate) with the most tolerant one.

    Leaves the plan without a trajectory when not even a failure-free one
    spans the path (:func:`~ftp.planner.best_effort.most_tolerant`), and says so
    in the blocking message.
    """
    clock = time.perf_counter()
    found = most_tolerant(plan.problem, plan.sets)
    plan.timings["best effort"] = time.perf_counter() - clock
    assert plan.blocking is not None
    if found is None:
        plan.blocking = replace(plan.blocking, no_best_effort=True)
        return plan
    plan.trajectory = found.trajectory
    plan.best_effort = found.prediction
    return plan


def structurally_intolerable(
    problem: PlanningProblem, losses: list[StructuralLoss], timings: dict[str, float]
) -> Plan:
    """The plan of a task some joint's failure can never be tolerated in (no sets, no path)."""
    return Plan(
        task_name=problem.task.name,
        joint_names=problem.robot.joint_names,
        times=problem.times,
        targets=problem.targets,
        found=False,
        trajectory=None,
        sets=[],
        regions=[],
        graph=nx.DiGraph(),
        region_path=None,
        blocking=Blocking.structural(losses),
        problem=problem,
        timings=timings,
        alternate_steps=0,
        settings=problem.settings,
    )


def solve(
    problem: PlanningProblem,
    progress: Progress | None = None,
    viewer: PlanObserver | None = None,
    *,
    refine: bool = True,
    best_effort: bool = False,
    structure: Structure | None = None,
) -> Plan:
    """Run both parts of the algorithm on a built problem.

    First the structural check (:func:`ftp.planner.structure.structural_losses`): when
    some joint's failure leaves the arm unable to move in a task direction at
    every posture, no path can tolerate it, and the plan says so at once
    (``found`` false, no sets, the reason in ``blocking.message``);
    with ``best_effort`` the sets are swept all the same, for the best effort.

    The plan is never certified here: a trajectory found is a candidate
    (``found`` true, ``fault_tolerant`` false) until failure injection
    passes it (:func:`ftp.certification.certify`, which :func:`ftp.plan`
    runs).

    When no candidate is found, and ``refine`` is set, the
    verdict is re-checked by planning again at :func:`refined_settings`:
    "none exists" is reported only if the refinement agrees (with the closest
    miss, :func:`~ftp.planner.graph.closest_intersection`, in the blocking
    message), and the refinement's plan is returned if it finds one
    (:attr:`Plan.refinements` says so).

    Args:
        problem: The built problem.
        progress: Called as ``progress(phase, done, total)``.
        viewer: Shown each swept step, then the plan (a
            :class:`ftp.viz.viewer.Viewer`, say), or ``None``.
        refine: Re-check a "none" verdict at a refined resolution; without
            it such a verdict says none was found at this resolution
            (``blocking.not_rechecked``), not that none exists.
        best_effort: When no candidate is found, plan the one that
            tolerates the largest share of failures, weighted by the task's
            failure rates (:mod:`ftp.planner.best_effort`): ``trajectory``
            is then set, ``found`` stays false and ``best_effort``
            says what it tolerates.
        structure: The structural check of ``problem.robot``, already done
            (:func:`ftp.planner.structure.check_structure`); done here when ``None``.
    """
    on_step: StepCallback | None = None if viewer is None else viewer.show_step
    structure = check_structure(problem.robot) if structure is None else structure
    losses = structure.losses
    timings: dict[str, float] = {"structure": structure.elapsed_s}
    if losses and not best_effort:  # a proof over all postures: no sweep, no refinement
        return structurally_intolerable(problem, losses, timings)
    sampled = is_sampled(problem)  # the method: sampled preimages, F_j by simulation
    clock = time.perf_counter()
    preimages = (sample_preimages if sampled else compute_preimages)(problem, progress)
    timings["preimages"] = time.perf_counter() - clock

    clock = time.perf_counter()
    sweep = sweep_sampled if sampled else sweep_tolerant_sets
    sets, evaluated = sweep(problem, preimages, progress, on_step)
    timings["tolerant_sets"] = time.perf_counter() - clock

    clock = time.perf_counter()
    regions = [find_regions(k, s) for k, s in enumerate(sets)]
    graph = region_graph(problem, sets, regions).graph
    start, sequence = search_from_start(problem, graph, sets[0], regions[0])
    timings["graph"] = time.perf_counter() - clock

    clock = time.perf_counter()
    trajectory = None
    blocking = None
    names = problem.robot.joint_names
    if sequence is None and losses:
        blocking = Blocking.structural(losses)
    elif sequence is None:
        blocking = _why_none(problem, sets, graph)
        if sampled:
            reason = sampled_none_reason(blocking.reason, problem.settings)
            blocking = replace(blocking, reason=reason)
        elif problem.joints_beyond_the_window:
            reason = unreached_none_reason(blocking.reason, problem.joints_beyond_the_window)
            blocking = replace(blocking, reason=reason)
    else:
        trajectory = select_trajectory(
            [regions[k][i] for k, i in sequence],
            sets,
            problem.spacing,
            float(np.deg2rad(problem.settings.margin_deg)),
            problem.settings.smoothness,
            problem.times,
            problem.robot.velocity_limit,
        )
        if sets[0].preimage.needs_smoothing:
            trajectory = smooth_on_mesh(problem, trajectory, sets)
    timings["trajectory"] = time.perf_counter() - clock
    result = Plan(
        task_name=problem.task.name,
        joint_names=names,
        times=problem.times,
        targets=problem.targets,
        found=sequence is not None,
        trajectory=trajectory,
        sets=sets,
        regions=regions,
        graph=graph,
        region_path=sequence,
        blocking=blocking,
        problem=problem,
        timings=timings,
        alternate_steps=evaluated,
        settings=problem.settings,
        start=start,
    )
    if sequence is None and not refine and not losses:  # no claim that none exists
        assert result.blocking is not None
        result.blocking = replace(result.blocking, not_rechecked=True)
    if sequence is None and refine and not losses:
        result = _refine(problem, result, progress, best_effort, structure)
    elif sequence is None and best_effort:
        result = _with_best_effort(result)
    if viewer is not None:
        viewer.show_plan(result)
    return result
