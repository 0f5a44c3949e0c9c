"""Newton steps and projections onto a task-space level set, compiled.

The least-norm Newton step toward :math:`f(\\theta) = p` and the projection
of each posture onto it (:mod:`ftp.preimage.tracing`).
"""

from __future__ import annotations

import math

import numpy as np

from .jit import jit
from .linalg import dls_one
from .task import evaluate_task, work_arrays

__all__ = ["newton_kernel", "project_kernel"]


@jit
def newton_kernel(
    start: int,
    stop: int,
    q: np.ndarray,
    keep: np.ndarray,
    target: np.ndarray,
    rot0: np.ndarray,
    trans0: np.ndarray,
    tip_rot: np.ndarray,
    tip_trans: np.ndarray,
    kind: int,
    position_dim: int,
    dim: int,
    rotation_goal: np.ndarray,
    constant2: float,
    want_step: bool,
    out_step: np.ndarray,
    out_residual: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """Residual :math:`|p - f(\\theta)|` and least-norm Newton step of rows ``start:stop``.

    The step is :math:`J^T (J J^T + c I)^{-1} (p - f)` over the joints with
    ``keep`` true (the others get 0), the projections' step
    (:func:`ftp.preimage.tracing.project`); only the residual when not
    ``want_step``.
    """
    w = work_arrays(q.shape[1], dim)
    err, task_jac, g, work, y = w[8], w[9], w[10], w[11], w[12]
    chain = (rot0, trans0, tip_rot, tip_trans)
    for p in range(start, stop):
        out_residual[p] = evaluate_task(
            q[p], target, want_step, chain, kind, position_dim, rotation_goal, w
        )
        if want_step:
            dls_one(task_jac, err, keep, 0.0, 0.0, constant2, False, g, work, y, out_step[p])


@jit
def project_kernel(
    start: int,
    stop: int,
    q: np.ndarray,
    keep: np.ndarray,
    target: np.ndarray,
    until: int,
    early: bool,
    max_step: float,
    tol: float,
    rot0: np.ndarray,
    trans0: np.ndarray,
    tip_rot: np.ndarray,
    tip_trans: np.ndarray,
    kind: int,
    position_dim: int,
    dim: int,
    rotation_goal: np.ndarray,
    constant2: float,
    done: np.ndarray,
    out_ok: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """Newton steps of rows ``start:stop`` of ``q`` toward :math:`f = p`, in place, each alone.

    Row ``p`` has taken ``done[p]`` steps; it takes more, each a least-norm
    step (clipped to ``max_step``) after its residual, until it has taken
    ``until`` (or, with ``early``, until its residual is below ``tol``).
    ``done[p]`` gets the steps taken, ``out_ok[p]`` whether the last
    residual was below ``tol``. :func:`ftp.preimage.tracing.project` runs it
    twice to take a batch's steps (the rows are not wrapped here).
    """
    n = q.shape[1]
    w = work_arrays(n, dim)
    err, task_jac, g, work, y = w[8], w[9], w[10], w[11], w[12]
    step = np.empty(n)
    chain = (rot0, trans0, tip_rot, tip_trans)
    for p in range(start, stop):
        row = q[p]
        it = done[p]
        # a residual before each step, then the last one (no Jacobian needed
        # there): one call site of the inlined helper
        while True:
            last = it >= until
            residual = evaluate_task(
                row, target, not last, chain, kind, position_dim, rotation_goal, w
            )
            converged = residual < tol
            if last or (early and converged):
                break
            dls_one(task_jac, err, keep, 0.0, 0.0, constant2, False, g, work, y, step)
            norm2 = 0.0
            for k in range(n):
                norm2 += step[k] * step[k]
            scale = min(1.0, max_step / max(math.sqrt(norm2), 1e-300))
            for k in range(n):
                row[k] = row[k] + step[k] * scale
            it += 1
        done[p] = it
        out_ok[p] = converged
