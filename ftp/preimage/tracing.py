"""Numerical computation of preimages for r = 1.

A component of :math:`\\Sigma(p)` is found by projecting random seed postures
onto :math:`f(\\theta) = p` (least-norm Newton steps) and tracing the curve by
tangent continuation: predictor along the null vector :math:`t` of the task
Jacobian (:math:`J t = 0`), corrector by Newton projection, until the curve
closes on the torus. Seeds that fall on no traced component start new ones, so
every component that a seed reaches is found.

Along the path, :func:`continue_preimage` moves the samples of
:math:`\\Sigma(p_k)` onto :math:`\\Sigma(p_{k+1})` by least-norm projection and
resamples them; a fresh search is made when that fails (the topology changed)
or when a random seed lands on no known component.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol

import numpy as np

from .. import kernels
from ..angles import wrap
from ..linalg import damped_least_squares
from ..model.kinematics import SerialChain
from ..model.task_space import TaskSpace
from .polyline import PreimagePolyline, resample

__all__ = [
    "ErrorJacobian",
    "ForwardMap",
    "KinematicMap",
    "Newton",
    "NEWTON_DAMPING",
    "Projection",
    "project",
    "find_preimage",
    "continue_preimage",
]

RESIDUAL_TOL = 1e-9  # [m] a posture is on the preimage when |p - f| is below


class ErrorJacobian(NamedTuple):
    """Task error and task Jacobian of a batch of postures.

    Attributes:
        error: :math:`p - f(\\theta)` (N, m), in task units ([m], and [rad]
            for an orientation part).
        jacobian: :math:`\\partial f / \\partial \\theta` (N, m, n); not
            meaningful when it was not requested.
    """

    error: np.ndarray
    jacobian: np.ndarray


class ForwardMap(Protocol):
    """A batched forward map :math:`f: T^n \\to` task space (what tracing needs).

    :class:`KinematicMap` is the arm's own; the mesh builder's
    :class:`~ftp.preimage.slicing.FixedJointMap` holds one joint fixed.
    """

    @property
    def n(self) -> int:
        """Number of (free) joints."""
        ...

    def error_and_jacobian(
        self, q_batch: np.ndarray, target: np.ndarray, jacobian: bool = True
    ) -> ErrorJacobian:
        """Task error :math:`p - f(\\theta)` (N, m) and task Jacobian (N, m, n)."""
        ...

    def newton_steps(self, q_batch: np.ndarray, target: np.ndarray, step: bool = True) -> Newton:
        """Residuals and least-norm Newton steps toward ``target`` (see :class:`Newton`)."""
        ...

    def project_compiled(
        self, q_batch: np.ndarray, target: np.ndarray, iterations: int, max_step: float, tol: float
    ) -> Projection | None:
        """:func:`project` of the batch, compiled; ``None`` where not compiled."""
        ...


class Newton(NamedTuple):
    """Residuals and least-norm Newton steps of a batch (:meth:`ForwardMap.newton_steps`).

    Attributes:
        residual: :math:`|p - f(\\theta)|` (N,).
        step: :math:`J^T (J J^T + \\mu I)^{-1} (p - f(\\theta))` (N, n),
            :math:`\\mu` = ``NEWTON_DAMPING``; zeros when not requested.
    """

    residual: np.ndarray
    step: np.ndarray


#: The tiny damping :math:`\\mu` of the projections' Newton steps.
NEWTON_DAMPING = 1e-9


class Projection(NamedTuple):
    """Result of :func:`project`.

    Attributes:
        postures: Projected postures (N, n) [rad], wrapped.
        converged: Whether each reached :math:`\\lVert p - f \\rVert <` tol (N,).
    """

    postures: np.ndarray
    converged: np.ndarray


@dataclass(frozen=True)
class KinematicMap:
    """The forward map :math:`f` of an arm in its task space, batched (a :class:`ForwardMap`)."""

    chain: SerialChain
    space: TaskSpace

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.chain.n

    def error_and_jacobian(
        self, q_batch: np.ndarray, target: np.ndarray, jacobian: bool = True
    ) -> ErrorJacobian:
        """Task error :math:`p - f(\\theta)` (N, m) and task Jacobian (N, m, n)."""
        space = self.space
        state = self.chain.evaluate(q_batch, jacobian=jacobian, rotation=space.needs_rotation)
        err = space.error(state.tip_rotation_world, state.tip_position_world, target)
        if not jacobian:
            return ErrorJacobian(err, np.zeros((len(err), space.dim, self.chain.n)))
        return ErrorJacobian(err, space.jacobian(state.jacobian_world, state.tip_rotation_world))

    @property
    def kernel_arguments(self) -> tuple[Any, ...]:
        """The chain and the task space as the compiled kernels take them.

        ``(rot0, trans0, tip_rot, tip_trans, kind, position_dim, dim,
        parameters)``: :attr:`SerialChain.kernel_arrays` then the space's
        ``kernel_kind``, dimensions and ``kernel_rotation``.
        """
        space = self.space
        return (
            *self.chain.kernel_arrays,
            space.kernel_kind,
            space.position_dim,
            space.dim,
            space.kernel_rotation,
        )

    def newton_steps(
        self,
        q_batch: np.ndarray,
        target: np.ndarray,
        step: bool = True,
        fixed: int | None = None,
    ) -> Newton:
        """Residuals and least-norm Newton steps, joint ``fixed`` (if any) held.

        Compiled (:func:`ftp.kernels.newton_kernel`) when the task space has a
        ``kernel_kind``; otherwise from :meth:`error_and_jacobian`.
        """
        q_batch = np.ascontiguousarray(np.atleast_2d(q_batch), dtype=np.float64)
        count, n = q_batch.shape
        keep = _kept(n, fixed)
        if self.space.kernel_kind is None:
            err, jac = self.error_and_jacobian(q_batch, target, jacobian=step)
            residual = np.linalg.norm(err, axis=1)
            if not step:
                return Newton(residual, np.zeros_like(q_batch))
            return Newton(
                residual, damped_least_squares(jac, err, ~keep, constant=NEWTON_DAMPING).x
            )
        steps = np.zeros((count, n))
        residual = np.empty(count)
        kernels.run_rows(
            kernels.newton_kernel,
            count,
            q_batch,
            keep,
            np.ascontiguousarray(target, dtype=np.float64),
            *self.kernel_arguments,
            NEWTON_DAMPING,
            step,
            steps,
            residual,
        )
        return Newton(residual, steps)

    def project_compiled(
        self,
        q_batch: np.ndarray,
        target: np.ndarray,
        iterations: int,
        max_step: float,
        tol: float,
        fixed: int | None = None,
    ) -> Projection | None:
        """:func:`project` of the batch, compiled (:func:`ftp.kernels.project_kernel`).

        The very steps of :func:`project`'s loop, which stops at the first
        step count :math:`i^*` at which every residual is below ``tol`` (else
        after ``iterations``), with each row on its own (so the rows may be
        split over threads): first each row steps until its own residual is
        below ``tol`` (:math:`c_p` steps, or ``iterations`` when it never
        is); :math:`i^* = \\max_p c_p` when every row got there, else
        ``iterations``; then every row steps on to :math:`i^*`. Should a
        residual be above ``tol`` again there, one more step for every row
        is tried, as the loop would. ``None`` when the task space has no
        ``kernel_kind``.
        """
        if self.space.kernel_kind is None:
            return None
        q = np.array(np.atleast_2d(q_batch), dtype=np.float64, order="C")
        count = len(q)
        done = np.zeros(count, dtype=np.int64)
        ok = np.empty(count, dtype=np.bool_)
        fixed_args = (_kept(q.shape[1], fixed), np.ascontiguousarray(target, dtype=np.float64))
        tail = (float(max_step), float(tol), *self.kernel_arguments, NEWTON_DAMPING, done, ok)
        iterations = int(iterations)
        kernels.run_rows(kernels.project_kernel, count, q, *fixed_args, iterations, True, *tail)
        until = int(done.max()) if count and ok.all() else iterations
        while count:
            kernels.run_rows(kernels.project_kernel, count, q, *fixed_args, until, False, *tail)
            if until >= iterations or ok.all():
                break
            until += 1
        return Projection(wrap(q), ok)


def _kept(n: int, fixed: int | None) -> np.ndarray:
    """The joints a step may move (n,): all but ``fixed``."""
    keep = np.ones(n, dtype=np.bool_)
    if fixed is not None:
        keep[fixed] = False
    return keep


def project(
    kmap: ForwardMap,
    q_batch: np.ndarray,
    target: np.ndarray,
    iterations: int = 6,
    max_step: float = 0.3,
    tol: float = RESIDUAL_TOL,
) -> Projection:
    """Least-norm Newton projection of postures onto :math:`f(\\theta) = p`.

    Each iteration is :math:`\\theta \\leftarrow \\theta + J^+ (p - f(\\theta))`,
    the step clipped to ``max_step`` [rad].

    Returns:
        The :class:`Projection` ``(postures (N, n), converged (N,))``.
    """
    q = np.array(q_batch, dtype=float)
    compiled = kmap.project_compiled(q, target, iterations, max_step, tol)
    if compiled is not None:  # the same steps
        return compiled
    for _ in range(iterations):
        residual, step = kmap.newton_steps(q, target)
        if np.all(residual < tol):
            return Projection(wrap(q), residual < tol)
        norm = np.linalg.norm(step, axis=1, keepdims=True)
        q = q + step * np.minimum(1.0, max_step / np.maximum(norm, 1e-300))
    residual, _ = kmap.newton_steps(q, target, step=False)
    return Projection(wrap(q), residual < tol)


def _null_vector(jac: np.ndarray) -> np.ndarray:
    """Unit null vector of an (m, m + 1) Jacobian."""
    _, _, vt = np.linalg.svd(jac)
    return vt[-1]


def trace_component(
    kmap: ForwardMap, q0: np.ndarray, target: np.ndarray, step: float, max_steps: int = 20000
) -> tuple[np.ndarray, bool]:
    """Trace the component through ``q0`` by tangent continuation.

    Returns:
        ``(vertices (M, n), closed)``; vertices are spaced about ``step`` [rad].
    """
    points = [wrap(q0)]
    _, jac = kmap.error_and_jacobian(q0[None], target)
    tangent = _null_vector(jac[0])
    q = points[0]
    travelled = 0.0
    for _ in range(max_steps):
        h = step
        while True:
            candidate, ok = project(kmap, (q + h * tangent)[None], target, iterations=8)
            if ok[0] and np.linalg.norm(wrap(candidate[0] - q)) < 2.0 * h:
                break
            h /= 2.0
            if h < step / 64:
                return np.array(points), False
        q_new = candidate[0]
        travelled += float(np.linalg.norm(wrap(q_new - q)))
        if travelled > 3 * step and np.linalg.norm(wrap(q_new - points[0])) < 0.75 * step:
            return np.array(points), True
        _, jac = kmap.error_and_jacobian(q_new[None], target)
        new_tangent = _null_vector(jac[0])
        tangent = new_tangent if new_tangent @ tangent >= 0 else -new_tangent
        points.append(q_new)
        q = q_new
    return np.array(points), False


def _orient_like(loop: np.ndarray, reference: PreimagePolyline | None) -> np.ndarray:
    """Roll (and maybe reverse) a closed loop to start near a reference origin."""
    if reference is None or reference.size == 0:
        return loop
    origins = reference.postures[reference.offsets[:-1]]
    d = np.linalg.norm(wrap(loop[:, None, :] - origins[None]), axis=2)
    i, c = np.unravel_index(np.argmin(d), d.shape)
    loop = np.roll(loop, -i, axis=0)
    ref = reference.component(int(c))
    if len(ref) > 1 and len(loop) > 1 and wrap(loop[1] - loop[0]) @ wrap(ref[1] - ref[0]) < 0:
        loop = np.vstack([loop[:1], loop[:0:-1]])
    return loop


def find_preimage(
    kmap: ForwardMap,
    target: np.ndarray,
    spacing: float,
    rng: np.random.Generator,
    seeds: int = 64,
    trace_step: float = 0.035,
    reference: PreimagePolyline | None = None,
) -> PreimagePolyline | None:
    """Fresh search for every component of :math:`\\Sigma(p)`.

    Args:
        kmap: The forward map.
        target: The point ``p`` (position part of the task coordinates).
        spacing: Sample spacing of the result [rad].
        rng: Random generator for the seeds.
        seeds: Number of random seed postures.
        trace_step: Continuation step [rad].
        reference: Preimage of the previous path point, to align the
            parameter origin and direction of the new components.

    Returns:
        The preimage, or ``None`` when no seed reaches ``p`` (unreachable).
    """
    starts = rng.uniform(-np.pi, np.pi, (seeds, kmap.n))
    on, ok = project(kmap, starts, target, iterations=60)
    on = on[ok]
    if len(on) == 0:
        return None
    loops: list[np.ndarray] = []
    closed: list[bool] = []
    uncovered = np.ones(len(on), dtype=bool)
    while uncovered.any():
        first = int(np.flatnonzero(uncovered)[0])
        q0 = on[first]
        verts, is_closed = trace_component(kmap, q0, target, trace_step)
        loop = resample(verts, is_closed, spacing)
        loop, _ = project(kmap, loop, target, iterations=4)
        loops.append(_orient_like(loop, reference) if is_closed else loop)
        closed.append(is_closed)
        dist = PreimagePolyline.from_loops([verts], [is_closed]).nearest(on).distance
        uncovered &= dist > 1.5 * trace_step
        uncovered[first] = False
    return PreimagePolyline.from_loops(loops, closed)


def continue_preimage(
    previous: PreimagePolyline,
    kmap: ForwardMap,
    target: np.ndarray,
    spacing: float,
    rng: np.random.Generator,
    probes: int = 8,
    probe_iterations: int = 15,
) -> PreimagePolyline | None:
    """Carry :math:`\\Sigma(p_k)` to :math:`\\Sigma(p_{k+1})` by least-norm motion.

    Each component is resampled at uniform arc length from its first sample
    (which carries the parameter origin along the path) and every sample is
    projected onto the new point; a few random probes check that no new
    component appeared.

    Returns:
        The new preimage, or ``None`` when the topology may have changed (a
        sample failed to converge, a component tore, or a probe found a
        component that is not covered); the caller then searches afresh.
    """
    loops = []
    for c in range(previous.n_components):
        closed = bool(previous.closed[c])
        part = resample(previous.component(c), closed, spacing)
        moved, ok = project(kmap, part, target, iterations=6)
        if not ok.all():
            return None
        steps = np.diff(moved, axis=0, append=moved[:1]) if closed else np.diff(moved, axis=0)
        if np.linalg.norm(wrap(steps), axis=1).max() > 2.0 * spacing:
            return None
        loops.append(moved)
    result = PreimagePolyline.from_loops(loops, list(previous.closed))
    if probes:
        starts = rng.uniform(-np.pi, np.pi, (probes, kmap.n))
        on, ok = project(kmap, starts, target, iterations=probe_iterations)
        if ok.any():
            dist = result.nearest(on[ok]).distance
            if np.any(dist > 2.0 * spacing + 1e-6):
                return None
    return result
