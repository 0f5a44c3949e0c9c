"""Whole alternate trajectories, one posture's loop each, compiled.

From the posture a joint fails at to the landing on the goal: the sub-steps,
the damped least-squares steps with the failed joint locked, the joint
limits, the singularity floor and the corrector steps, in one loop per
posture (:func:`ftp.planner.sweep.trace_alternate_causes`).
``tests/test_kernels.py`` checks them against a re-implementation with
Pinocchio and numpy.
"""

from __future__ import annotations

import numpy as np

from .jit import inline, jit
from .linalg import dls_one
from .task import evaluate_task, work_arrays

__all__ = ["alternate_kernel"]


@inline
def _advance(q: np.ndarray, dq: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> bool:
    """``q += dq``; whether every joint is then within ``[lower, upper]`` (NaN is not)."""
    inside = True
    for k in range(q.shape[0]):
        q[k] += dq[k]
        if not (q[k] >= lower[k] and q[k] <= upper[k]):
            inside = False
    return inside


@jit
def alternate_kernel(
    start: int,
    stop: int,
    q_start: np.ndarray,
    keep: np.ndarray,
    targets: np.ndarray,
    first: int,
    extra: int,
    rot0: np.ndarray,
    trans0: np.ndarray,
    tip_rot: np.ndarray,
    tip_trans: np.ndarray,
    kind: int,
    position_dim: int,
    dim: int,
    rotation_goal: np.ndarray,
    damping2: float,
    threshold2: float,
    sigma_floor: float,
    lower: np.ndarray,
    upper: np.ndarray,
    landing_tolerance: float,
    out_q: np.ndarray,
    out_flags: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """Alternate trajectories of rows ``start:stop`` (see ``trace_alternate_causes``).

    Row ``p`` starts at ``q_start[p]`` with the joints where ``keep[p]`` is
    false locked; it takes one damped least-squares step toward each of the
    ``S`` sub-step targets ``targets[:S]`` and ``first`` steps toward the goal
    ``targets[S]`` (``targets`` has ``S + 1`` rows), then up to ``extra``
    more while it is within limits and above the floor and farther than
    ``landing_tolerance`` from the goal. ``out_q[p]`` gets the end posture,
    ``out_flags[p]`` (in limits, above floor, landed). ``lower``/``upper``
    are the limits with the margin already applied.
    """
    n = q_start.shape[1]
    steps = targets.shape[0] - 1
    w = work_arrays(n, dim)
    err, task_jac, g, work, y = w[8], w[9], w[10], w[11], w[12]
    dq = np.empty(n)
    goal = targets[steps]
    chain = (rot0, trans0, tip_rot, tip_trans)
    # sigma_min itself only where the floor is above the damping threshold
    # (else sigma^2 > threshold^2, a Cholesky test, settles both)
    exact = sigma_floor * sigma_floor > threshold2
    for p in range(start, stop):
        q = out_q[p]
        for k in range(n):
            q[k] = q_start[p, k]
        in_limits = True
        above = True
        landed = False
        done = 0
        # One loop, one call site of each inlined helper (a third of the code
        # to compile): the steps s < steps + first toward targets[s] (the
        # goal from s = steps on), then up to ``extra`` more toward the goal.
        s = 0
        while True:
            target = targets[s] if s < steps else goal
            distance = evaluate_task(q, target, True, chain, kind, position_dim, rotation_goal, w)
            extending = s >= steps + first
            if extending:
                landed = distance < landing_tolerance
                if not (in_limits and above and not landed and done < extra):
                    break
                done += 1
            sigma = dls_one(
                task_jac, err, keep[p], damping2, threshold2, 0.0, exact, g, work, y, dq
            )
            above = above and sigma >= sigma_floor  # (true while extending)
            in_limits = _advance(q, dq, lower, upper) and in_limits
            s += 1
        out_flags[p, 0] = in_limits
        out_flags[p, 1] = above
        out_flags[p, 2] = landed
