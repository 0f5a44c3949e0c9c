"""Whole executor runs, one run's tick loop each, compiled.

The loop :meth:`ftp.execution.control.Executor.run` states, for one run from
its first simulated tick to the end of the path: at each control instant
:math:`t_k` the task error :math:`e` and Jacobian :math:`J` (the failed
joint's column zeroed while :math:`t^* \\le t_k < t_2`), then

.. math::

    \\dot\\theta = J^* (\\alpha e + \\dot p_k)
        + (I - J^* J)(v_k + \\beta\\,\\mathrm{wrap}(\\theta_{ft}(t_k) - \\theta)),
    \\qquad \\theta \\leftarrow \\theta + T_k \\dot\\theta,

with :math:`J^* = J^T (J J^T + \\lambda^2 I)^{-1}` the damped inverse
(:func:`~ftp.kernels.linalg.dls_one`), the locked joint's velocity zero,
the null-space term only while no joint is locked and only with a
reference, and no command at the last instant (only its record). The
record of each instant is the posture, :math:`|e|` over the position
coordinates and :math:`\\sigma_{min}` of the locked Jacobian.

``tests/test_verify.py`` checks the runs against the executor's numpy loop
and a straightforward loop of Pinocchio-checked parts to 1e-12.
"""

from __future__ import annotations

import math

import numpy as np

from .jit import jit
from .linalg import dls_factored, dls_one
from .task import evaluate_task, work_arrays
from .torus import wrap

__all__ = ["execute_kernel"]


@jit
def execute_kernel(
    start: int,
    stop: int,
    runs: np.ndarray,
    first_tick: np.ndarray,
    q_start: np.ndarray,
    joints: np.ndarray,
    lock_start: np.ndarray,
    lock_end: np.ndarray,
    times: np.ndarray,
    targets: np.ndarray,
    task_velocity: np.ndarray,
    reference: np.ndarray,
    feed_forward: np.ndarray,
    pull: bool,
    gain: float,
    nullspace_gain: float,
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
    out_postures: np.ndarray,
    out_error: np.ndarray,
    out_sigma: np.ndarray,
    out_simulated: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """Simulate the runs ``runs[start:stop]`` of a batch, each over its ticks.

    Run ``b`` starts at tick ``first_tick[b]`` (none when it is ``len(times)``)
    from ``q_start[b]``; joint ``joints[b]`` (``-1``: none) is locked while
    ``lock_start[b] <= t < lock_end[b]``. Per tick ``k``: the path's point
    ``targets[k]`` (T, position_dim), the chord velocity ``task_velocity[k]``
    (T - 1, dim), the reference ``reference[k]`` and its chord velocity
    ``feed_forward[k]`` (T, n) and (T - 1, n), read only when ``pull`` (a
    reference and :math:`\\beta` = ``nullspace_gain`` > 0). ``gain`` is
    :math:`\\alpha`; ``damping2`` and ``threshold2`` are :math:`\\lambda_{max}^2`
    and :math:`\\epsilon^2`; the chain and space arguments are those of
    :func:`~ftp.kernels.task.evaluate_task`. Writes rows ``b`` of
    ``out_postures`` (B, T, n), ``out_error`` and ``out_sigma`` (B, T) at the
    ticks simulated, and marks them in ``out_simulated`` (B, T).
    """
    n = q_start.shape[1]
    ticks = times.shape[0]
    w = work_arrays(n, dim)
    err, task_jac, g, work, y = w[8], w[9], w[10], w[11], w[12]
    chain = (rot0, trans0, tip_rot, tip_trans)
    keep = np.empty(n, dtype=np.bool_)
    command = np.empty(dim)
    moved = np.empty(dim)  # J c of the null-space command c
    qdot = np.empty(n)
    pulled = np.empty(n)  # the null-space command c
    back = np.empty(n)  # J* J c
    q = np.empty(n)
    for p in range(start, stop):
        b = runs[p]
        joint = joints[b]
        for k in range(n):
            q[k] = q_start[b, k]
        for tick in range(first_tick[b], ticks):
            t = times[tick]
            locked = joint >= 0 and t >= lock_start[b] and t < lock_end[b]
            for k in range(n):
                keep[k] = True
            if locked:
                keep[joint] = False
            evaluate_task(q, targets[tick], True, chain, kind, position_dim, rotation_goal, w)
            last = tick + 1 == ticks
            for a in range(dim):
                command[a] = gain * err[a]
                if not last:  # (the last tick's sigma_min does not depend on the command)
                    command[a] = command[a] + task_velocity[tick, a]
            sigma = dls_one(
                task_jac, command, keep, damping2, threshold2, 0.0, True, g, work, y, qdot
            )
            norm2 = 0.0
            for a in range(position_dim):
                norm2 += err[a] * err[a]
            for k in range(n):
                out_postures[b, tick, k] = q[k]
            out_error[b, tick] = math.sqrt(norm2)
            out_sigma[b, tick] = sigma
            out_simulated[b, tick] = True
            if last:
                break
            period = times[tick + 1] - t
            if pull and not locked:
                for k in range(n):
                    pulled[k] = feed_forward[tick, k] + nullspace_gain * wrap(
                        reference[tick, k] - q[k]
                    )
                for a in range(dim):
                    acc = 0.0
                    for k in range(n):
                        acc += task_jac[a, k] * pulled[k]
                    moved[a] = acc
                dls_factored(task_jac, moved, keep, g, y, back)  # (g: dls_one's factor)
                for k in range(n):
                    qdot[k] = qdot[k] + (pulled[k] - back[k])
            for k in range(n):
                q[k] = q[k] + period * qdot[k]
