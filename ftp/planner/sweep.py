"""Part 1 of the algorithm: preimages along the path and the tolerant sets F_j.

For the last path point every posture in S is tolerant (paper eq. 3). Sweeping
backwards, a posture :math:`\\theta \\in \\Sigma(p_k)` is tolerant to a failure of
joint ``j`` when it is in S and the alternate trajectory
:math:`\\theta(t_{k+1}, j, t_k)` (the redundancy-resolution law run with joint
``j`` locked, in sub-steps) stays within the limits and away from
singularities and lands on :math:`\\Sigma(p_{k+1})` in :math:`F_j^{t_{k+1}}`
(paper eq. 5), and moves no joint faster than its velocity limit on its
chord, :math:`|\\mathrm{wrap}(\\theta_{j'}(t_{k+1}) - \\theta_{j'}(t_k))| /
(t_{k+1} - t_k) \\le v_{j'}` for every joint :math:`j' \\ne j` (the executor's
law, :func:`~ftp.execution.velocity.within_velocity_limits`: a chord above
the limit means some control period was above it). Membership is kept as a
value in [0, 1] per sample and read at the landing posture by linear
interpolation along the polyline segment it lies on, so the landing point is
never snapped to a sample (which would let the locked angle drift) and
verdicts converge as the sampling is refined; on a mesh (r = 2),
barycentrically in the triangle nearest the landing among the parts of the
mesh that keep the locked angle, within one component and one spacing
(:meth:`~ftp.preimage.Preimage.landing_value`). A sample is tolerant when its
value is at least 1/2.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .. import kernels
from ..exceptions import UnreachablePath
from ..execution.velocity import within_velocity_limits
from ..linalg import reduced_above_floor, smallest_singular_values
from ..preimage import (
    Preimage,
    PreimagePolyline,
    continue_preimage,
    find_preimage,
    find_preimage_mesh,
)
from ..progress import Progress
from .problem import PlanningProblem

__all__ = [
    "StepSets",
    "SweepResult",
    "AlternateEnds",
    "AlternateCauses",
    "alternate_within_velocity",
    "compute_preimages",
    "sweep_tolerant_sets",
    "Feasible",
    "feasible",
    "trace_alternate",
    "trace_alternate_causes",
    "trace_alternate_reference",
    "LANDING_TOLERANCE",
    "MIN_CORRECTORS",
]

StepCallback = Callable[[int, "StepSets"], None]

#: Task-space distance [m, rad] within which an alternate trajectory has
#: landed on the next path point.
LANDING_TOLERANCE = 1e-6
#: Corrector steps every alternate trajectory takes, by redundancy r (capped
#: by the ``correctors`` setting; r >= 3 takes r = 2's); more follow only where
#: they have not landed.
MIN_CORRECTORS = {1: 1, 2: 3}


@dataclass
class StepSets:
    """The sets of one path step.

    Attributes:
        preimage: :math:`\\Sigma(p_k)`.
        in_s: Whether each sample is in S for a failure of each joint (n, N):
            within limits, collision free and the reduced arm's smallest
            singular value above the floor.
        tolerance: Membership value of :math:`F_j` (n, N) in [0, 1].
        passable: Whether the arm may pass through each sample without a
            failure (N,): within limits, collision free and the whole arm's
            smallest singular value above the floor. Given ``None``, it is
            set to where the sample is in S for some joint (which implies it).
    """

    preimage: Preimage
    in_s: np.ndarray
    tolerance: np.ndarray
    passable: np.ndarray = None  # type: ignore[assignment]  # set in __post_init__

    def __post_init__(self) -> None:
        if self.passable is None:
            self.passable = np.asarray(self.in_s.any(axis=0))

    @property
    def tolerant(self) -> np.ndarray:
        """:math:`F_j` membership (n, N)."""
        return self.tolerance >= 0.5

    @property
    def acceptable(self) -> np.ndarray:
        """:math:`A = \\cap_j F_j` membership (N,)."""
        return np.asarray(self.tolerant.all(axis=0))

    def status(self) -> np.ndarray:
        """Membership class of each sample (N,).

        0 acceptable, 1 tolerant to some failures only, 2 in S but tolerant to
        none, 3 outside S.
        """
        some = np.where(self.tolerant.any(axis=0), 1, 2)
        return np.asarray(np.where(self.acceptable, 0, np.where(~self.in_s.all(axis=0), 3, some)))


class SweepResult(NamedTuple):
    """Result of :func:`sweep_tolerant_sets`.

    Attributes:
        sets: The sets of every step, in path order.
        alternate_steps: Alternate trajectories traced (posture, joint, path
            step): those of a posture in S for that joint's failure whose next
            tolerant set is not empty (the others' values are 0 untraced).
    """

    sets: list[StepSets]
    alternate_steps: int


class AlternateEnds(NamedTuple):
    """Result of :func:`trace_alternate`.

    Attributes:
        postures: End postures (K, n) [rad] at :math:`t_{k+1}` (not wrapped).
        ok: Whether limits and the singularity margin held at every sub-step
            and corrector step, the end posture reached the path point to
            ``LANDING_TOLERANCE`` and the run's chord kept the velocity
            limits (K,).
    """

    postures: np.ndarray
    ok: np.ndarray


class AlternateCauses(NamedTuple):
    """Result of :func:`trace_alternate_causes`: :class:`AlternateEnds` with its causes apart.

    Attributes:
        postures: End postures (K, n) [rad] at :math:`t_{k+1}`.
        in_limits: Whether the limits held at every sub-step and corrector step (K,).
        above_floor: Whether the singularity margin held at every one (K,).
        landed: Whether the end posture reached the path point to
            ``LANDING_TOLERANCE`` (K,).
        within_velocity: Whether the run's chord from :math:`t_k` to
            :math:`t_{k+1}` kept every unlocked joint's velocity limit
            (:func:`~ftp.execution.velocity.within_velocity_limits`) (K,).
    """

    postures: np.ndarray
    in_limits: np.ndarray
    above_floor: np.ndarray
    landed: np.ndarray
    within_velocity: np.ndarray


def compute_preimages(problem: PlanningProblem, progress: Progress | None = None) -> list[Preimage]:
    """:math:`\\Sigma(p_k)` for every path point, by continuation along the path.

    Polylines for r = 1, meshes (:class:`~ftp.preimage.PreimageMesh`) for r = 2.

    Raises:
        UnreachablePath: At the first point no posture reaches.
    """
    if problem.robot.r == 2:
        return _compute_meshes(problem, progress)
    settings = problem.settings
    rng = np.random.default_rng(settings.seed)
    spacing = problem.spacing
    trace_step = float(np.deg2rad(settings.trace_step_deg))
    result: list[Preimage] = []
    previous: PreimagePolyline | None = None
    for k, target in enumerate(problem.targets):
        pre = None
        if previous is not None:
            pre = continue_preimage(previous, problem.kmap, target, spacing, rng)
        if pre is None:
            pre = find_preimage(
                problem.kmap, target, spacing, rng, settings.seeds, trace_step, reference=previous
            )
        if pre is None:
            raise UnreachablePath(problem.task.file, problem.times[k], target)
        result.append(pre)
        previous = pre
        if progress:
            progress("preimages", k + 1, problem.steps)
    return result


def _compute_meshes(problem: PlanningProblem, progress: Progress | None) -> list[Preimage]:
    """Meshes of :math:`\\Sigma(p_k)` for r = 2, each slice continued along the path."""
    settings = problem.settings
    rng = np.random.default_rng(settings.seed)
    trace_step = float(np.deg2rad(settings.trace_step_deg))
    result: list[Preimage] = []
    slices = None
    for k, target in enumerate(problem.targets):
        mesh, slices = find_preimage_mesh(
            problem.kmap, target, problem.spacing, rng, settings.seeds, trace_step, slices
        )
        if mesh.size == 0:
            raise UnreachablePath(problem.task.file, problem.times[k], target)
        result.append(mesh)
        if progress:
            progress("preimages", k + 1, problem.steps)
    return result


class Feasible(NamedTuple):
    """Result of :func:`feasible`.

    Attributes:
        in_s: Membership in S for a failure of each joint (n, N).
        passable: Whether the arm may pass through each posture without a
            failure (N,).
    """

    in_s: np.ndarray
    passable: np.ndarray


def feasible(problem: PlanningProblem, postures: np.ndarray, target: np.ndarray) -> Feasible:
    """Membership in S for a failure of each joint, and where the unfailed arm may pass.

    S: joint limits (less the problem's limit margin), no collision (coal),
    and :math:`\\sigma_{min}(J_{\\bar j}) >` ``sigma_min`` (times the
    problem's margin factor) for the reduced arm (a Cholesky test,
    :func:`~ftp.linalg.reduced_above_floor`); passable: the limits, no
    collision and :math:`\\sigma_{min}(J)` of the whole arm above the floor.
    """
    robot = problem.robot
    n = robot.n
    ok = problem.in_limits(postures)
    inside = np.flatnonzero(ok)  # coal only where the limits hold (18 % of the Panda's samples)
    ok[inside] = ~robot.world.collisions(postures[inside])
    # the singular values only where the limits and coal hold: elsewhere both sets say no
    inside = np.flatnonzero(ok)
    in_s = np.zeros((n, len(postures)), dtype=bool)
    passable = np.zeros(len(postures), dtype=bool)
    if inside.size:
        _, jac = problem.kmap.error_and_jacobian(postures[inside], target)
        floor = problem.sigma_floor
        in_s[:, inside] = reduced_above_floor(jac, floor)
        passable[inside] = smallest_singular_values(jac) > floor
    return Feasible(in_s, passable)


def trace_alternate(
    problem: PlanningProblem, postures: np.ndarray, locked: np.ndarray, k: int
) -> AlternateEnds:
    r"""Alternate trajectories from :math:`t_k` to :math:`t_{k+1}`.

    Runs the redundancy-resolution law with the locked joints' columns zeroed,
    in ``substeps`` sub-steps of the path, then corrects onto the path point
    :math:`p_{k+1}` until it lands. After a failure the law has no null-space
    term (least-norm motion), which keeps it Markovian: where the arm goes
    next depends only on where it is, as the backward sweep requires. For a
    reduced arm that is still redundant (r = 2) that is the self-motion it
    takes.

    The corrector is the law's own step
    :math:`\theta \leftarrow \theta + J_{\bar j}^*(p_{k+1} - f(\theta))`
    (:meth:`~ftp.execution.resolution.DampedLeastSquares.step`): every trajectory takes
    ``MIN_CORRECTORS[r]`` of them (one for r = 1, three for r = 2, whose
    least-norm steps also drift along the self-motion), then each one still
    farther than ``LANDING_TOLERANCE`` from :math:`p_{k+1}` (and within the
    limits and the singularity margin) takes more, up to ``correctors`` in
    all, until it lands. The verdict therefore does not hang on a fixed step
    count: on a pose task the orientation is nonlinear and one Newton step can
    leave an error of :math:`10^{-5}` that the next one removes. To first
    order a damped step scales the error along the smallest singular
    direction by :math:`\lambda^2 / (\sigma^2 + \lambda^2)`; with the
    default damping (:math:`\lambda_{max} = \sigma_{min}`, threshold
    :math:`2\sigma_{min}`) that factor is at most 3/7 for
    :math:`\sigma \ge \sigma_{min}`, so ten steps take an error of
    :math:`10^{-3}` below :math:`10^{-6}`, and quadratic Newton convergence
    does far better away from the margin.

    The velocity limits are checked on the run as a whole: its chord
    :math:`|\mathrm{wrap}(\theta_{j'}(t_{k+1}) - \theta_{j'}(t_k))| / (t_{k+1} - t_k)`
    against :math:`v_{j'}` for every joint :math:`j'` but the locked one
    (which holds still). The executor holds a velocity per control period, so
    the chord is the mean of the velocities it holds over the periods from
    :math:`t_k` to :math:`t_{k+1}` and a chord above :math:`v_{j'}` means some
    period above it (:mod:`ftp.execution.velocity`). A joint without a limit
    (:math:`v = \infty`) never binds, and nothing is computed when none has one.

    Args:
        problem: The planning problem.
        postures: Start postures (K, n) on :math:`\Sigma(p_k)`.
        locked: Locked-joint masks (K, n).
        k: Path step.

    Returns:
        The :class:`AlternateEnds` ``(postures (K, n), ok (K,))``: ok when
        limits and the singularity margin held at every sub-step and
        corrector step, the end posture reached the path to
        ``LANDING_TOLERANCE`` and the chord kept the velocity limits.
    """
    ends = trace_alternate_causes(problem, postures, locked, k)
    ok = ends.in_limits & ends.above_floor & ends.landed & ends.within_velocity
    return AlternateEnds(ends.postures, ok)


def trace_alternate_causes(
    problem: PlanningProblem, postures: np.ndarray, locked: np.ndarray, k: int
) -> AlternateCauses:
    """:func:`trace_alternate` with what went wrong kept apart (limits, floor, landing, velocity).

    A trajectory stops being corrected once the limits or the singularity
    margin fail, as in :func:`trace_alternate`; its ``landed`` is then what
    its last posture reached. ``within_velocity`` is the chord of the run
    from its start to its end posture (:func:`alternate_within_velocity`),
    the same in both implementations.

    Each trajectory runs start to end in the compiled
    :func:`ftp.kernels.alternate_kernel` (large batches over threads) when
    the task space has a ``kernel_kind``; :func:`trace_alternate_reference`
    otherwise.
    """
    space = problem.kmap.space
    if space.kernel_kind is None:
        return trace_alternate_reference(problem, postures, locked, k)
    settings = problem.settings
    law = problem.resolution
    robot = problem.robot
    sub_times = np.linspace(problem.times[k], problem.times[k + 1], settings.substeps + 1)[1:]
    targets = np.vstack([problem.task.path.position(sub_times), problem.targets[k + 1]])
    count = len(postures)
    out_q = np.empty((count, robot.n))
    flags = np.empty((count, 3), dtype=np.bool_)
    margin = problem.margins.limit_rad
    first = min(MIN_CORRECTORS.get(robot.r, MIN_CORRECTORS[2]), settings.correctors)
    kernels.run_rows(
        kernels.alternate_kernel,
        count,
        np.ascontiguousarray(postures, dtype=np.float64),
        np.ascontiguousarray(~np.asarray(locked, dtype=bool)),
        np.ascontiguousarray(targets, dtype=np.float64),
        first,
        settings.correctors - first,
        *problem.kmap.kernel_arguments,
        law.damping**2,
        law.threshold**2,
        problem.sigma_floor,
        np.asarray(robot.lower, dtype=np.float64) + margin,
        np.asarray(robot.upper, dtype=np.float64) - margin,
        LANDING_TOLERANCE,
        out_q,
        flags,
    )
    return AlternateCauses(
        out_q,
        flags[:, 0].copy(),
        flags[:, 1].copy(),
        flags[:, 2].copy(),
        alternate_within_velocity(problem, postures, out_q, locked, k),
    )


def alternate_within_velocity(
    problem: PlanningProblem, starts: np.ndarray, ends: np.ndarray, locked: np.ndarray, k: int
) -> np.ndarray:
    """Whether runs from :math:`t_k` to :math:`t_{k+1}` keep the velocity limits (K,), by chord.

    :func:`~ftp.execution.velocity.within_velocity_limits` with the step's
    interval :math:`t_{k+1} - t_k` and the robot's limits, the locked joints
    left out.

    Args:
        problem: The planning problem.
        starts: Postures at :math:`t_k` (K, n) [rad].
        ends: Postures at :math:`t_{k+1}` (K, n) [rad].
        locked: Locked-joint masks (K, n).
        k: Path step.
    """
    interval = float(problem.times[k + 1] - problem.times[k])
    return within_velocity_limits(starts, ends, interval, problem.robot.velocity_limit, locked)


def trace_alternate_reference(
    problem: PlanningProblem, postures: np.ndarray, locked: np.ndarray, k: int
) -> AlternateCauses:
    """:func:`trace_alternate_causes` in numpy, batch-wise (no compiled kernel).

    The path for task spaces the kernel does not evaluate (``kernel_kind``
    ``None``), and the independent implementation the kernel is tested
    against (``tests/test_sweep_kernel.py``).
    """
    settings = problem.settings
    robot = problem.robot
    law = problem.resolution
    kmap = problem.kmap
    path = problem.task.path
    t0, t1 = problem.times[k], problem.times[k + 1]
    goal = problem.targets[k + 1]
    sub_times = np.linspace(t0, t1, settings.substeps + 1)[1:]
    q = postures.copy()
    limits = np.ones(len(q), dtype=bool)
    floor = np.ones(len(q), dtype=bool)
    first = min(MIN_CORRECTORS.get(robot.r, MIN_CORRECTORS[2]), settings.correctors)
    for target in [*path.position(sub_times), *([goal] * first)]:
        err, jac = kmap.error_and_jacobian(q, target)
        dq, sigma = law.step(jac, err, locked)
        floor &= sigma >= problem.sigma_floor
        q = q + dq
        limits &= problem.in_limits(q)
    err, _ = kmap.error_and_jacobian(q, goal, jacobian=False)
    landed = np.linalg.norm(err, axis=1) < LANDING_TOLERANCE
    # correct until converged: only the rows still off the path step again
    active = np.flatnonzero(limits & floor & ~landed)
    if active.size:
        err, jac = kmap.error_and_jacobian(q[active], goal)
    for _ in range(settings.correctors - first):
        if not active.size:
            break
        dq, sigma = law.step(jac, err, locked[active])
        q_active = q[active] + dq
        q[active] = q_active
        floor[active] &= sigma >= problem.sigma_floor
        limits[active] &= problem.in_limits(q_active)
        err, jac = kmap.error_and_jacobian(q_active, goal)
        landed[active] = np.linalg.norm(err, axis=1) < LANDING_TOLERANCE
        keep = limits[active] & floor[active] & ~landed[active]
        active, err, jac = active[keep], err[keep], jac[keep]
    velocity = alternate_within_velocity(problem, postures, q, locked, k)
    return AlternateCauses(q, limits, floor, landed, velocity)


def sweep_tolerant_sets(
    problem: PlanningProblem,
    preimages: list[Preimage],
    progress: Progress | None = None,
    on_step: StepCallback | None = None,
) -> SweepResult:
    r"""Backward sweep of Part 1.

    Args:
        problem: The planning problem.
        preimages: :math:`\Sigma(p_k)` for every step.
        progress: Called as ``progress("tolerant sets", done, total)``.
        on_step: Called as ``on_step(k, sets_k)`` as soon as step k is swept
            (a viewer streams the sets from it).

    Returns:
        The :class:`SweepResult` ``(sets per step, alternate trajectories
        traced)``.
    """
    last = problem.steps - 1
    sets: list[StepSets | None] = [None] * problem.steps
    evaluated = 0
    for k in range(last, -1, -1):
        pre = preimages[k]
        in_s, passable = feasible(problem, pre.postures, problem.targets[k])
        if k == last:
            tolerance = in_s.astype(float)
        else:
            nxt = sets[k + 1]
            assert nxt is not None
            tolerance, traced = _step_tolerance(problem, pre, in_s, nxt, preimages[k + 1], k)
            evaluated += traced
        swept = sets[k] = StepSets(pre, in_s, tolerance, passable)
        if on_step is not None:
            on_step(k, swept)
        if progress:
            progress("tolerant sets", last - k + 1, problem.steps)
    return SweepResult([s for s in sets if s is not None], evaluated)


def _step_tolerance(
    problem: PlanningProblem,
    pre: Preimage,
    in_s: np.ndarray,
    nxt: StepSets,
    nxt_pre: Preimage,
    k: int,
) -> tuple[np.ndarray, int]:
    """:math:`F_j^{t_k}` membership values (n, N) and the alternate trajectories traced.

    A sample's value for joint ``j`` is 0 when it is outside S for that
    failure, whatever its alternate trajectory does (paper eq. 5: the
    tolerant set is a subset of S), and 0 when no sample of
    :math:`F_j^{t_{k+1}}` has a value above 0 (the interpolated landing
    value is then 0 wherever it lands). So only the other (sample, joint)
    pairs are traced; each trajectory is computed on its own, so their
    values are those of tracing all of them.
    """
    n, count = in_s.shape
    tolerance = np.zeros((n, count))
    reachable: np.ndarray = np.any(nxt.tolerance > 0.0, axis=1)
    active: np.ndarray = in_s & reachable[:, None]
    samples = [np.flatnonzero(active[j]) for j in range(n)]
    total = sum(len(rows) for rows in samples)
    if total == 0:
        return tolerance, 0
    counts = [len(rows) for rows in samples]
    starts = pre.postures[np.concatenate(samples)]
    locked = np.repeat(np.eye(n, dtype=bool), counts, axis=0)  # joint j for its block of rows
    bounds = np.cumsum([0, *counts])
    ends, ok = trace_alternate(problem, starts, locked, k)
    for j, rows in enumerate(samples):
        if not len(rows):
            continue
        block = slice(bounds[j], bounds[j + 1])
        value, landed = nxt_pre.landing_value(nxt.tolerance[j], ends[block], j, problem.spacing)
        tolerance[j, rows] = np.where(landed & ok[block], value, 0.0)
    return tolerance, total
