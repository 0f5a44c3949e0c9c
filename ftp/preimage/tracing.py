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
from typing import NamedTuple, Protocol

import numpy as np

from ..angles import wrap
from ..kinematics import SerialChain
from ..linalg import damped_least_squares
from ..task_space import TaskSpace
from .polyline import PreimagePolyline, resample

__all__ = [
    "ErrorJacobian",
    "ForwardMap",
    "KinematicMap",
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
    :class:`~ftp.preimage.mesh.FixedJointMap` holds one joint fixed.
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


def _least_norm_step(jac: np.ndarray, err: np.ndarray, damping: float = 1e-9) -> np.ndarray:
    """:math:`J^T (J J^T + \\mu I)^{-1} e` for a batch."""
    return damped_least_squares(jac, err, constant=damping).x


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
    for _ in range(iterations):
        err, jac = kmap.error_and_jacobian(q, target)
        residual = np.linalg.norm(err, axis=1)
        if np.all(residual < tol):
            return Projection(wrap(q), residual < tol)
        step = _least_norm_step(jac, err)
        norm = np.linalg.norm(step, axis=1, keepdims=True)
        q = q + step * np.minimum(1.0, max_step / np.maximum(norm, 1e-300))
    err, _ = kmap.error_and_jacobian(q, target, jacobian=False)
    return Projection(wrap(q), np.linalg.norm(err, axis=1) < tol)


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
