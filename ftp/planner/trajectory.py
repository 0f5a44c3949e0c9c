"""Part 2c: a smooth trajectory through a region sequence, away from boundaries.

Inside the chosen sequence of regions, one posture per step is picked by
dynamic programming over candidate samples of each region, minimising

.. math::

    \\sum_k \\Big(1 - \\frac{\\min(d_k, d_{max})}{d_{max}}\\Big)^2
    + w \\sum_k \\Big(\\frac{\\lVert \\theta_{k+1} - \\theta_k \\rVert}{\\delta}\\Big)^2,

with :math:`d_k` the distance to the region boundary along the preimage,
:math:`d_{max}` the margin beyond which a posture counts as safe, :math:`w` the
smoothness weight and :math:`\\delta` the median least-norm joint motion per
step (so the second term is scale free).

With velocity limits :math:`v_j` a step from :math:`\\theta_k` to
:math:`\\theta_{k+1}` whose chord
:math:`|\\mathrm{wrap}(\\theta_{k+1,j} - \\theta_{k j})| / (t_{k+1} - t_k)`
exceeds some :math:`v_j` is refused (infinite cost), with the executor's law
(:func:`~ftp.execution.velocity.run_chord_ratios`). Only the candidates
within the chosen regions are weighed: the region sequence is searched
without the limits, so a sequence none of whose candidates keep them is
taken as the unlimited search would take it, and certification refuses it
with the shortest duration (:func:`~ftp.certification.refuse_too_fast`).
The smoothing on a mesh (:func:`smooth_on_mesh`) moves postures toward
their neighbours' mean and is not checked against the limits.
"""

from __future__ import annotations

import numpy as np

from ..angles import wrap
from ..execution.velocity import run_chord_ratios
from ..preimage import project
from .problem import PlanningProblem
from .regions import Region
from .sweep import StepSets, feasible

__all__ = ["select_trajectory", "smooth_on_mesh"]

MAX_CANDIDATES = 64


def _candidates(region: Region) -> np.ndarray:
    """Positions (into ``region.samples``) of at most MAX_CANDIDATES samples."""
    if region.size <= MAX_CANDIDATES:
        return np.arange(region.size)
    return np.unique(np.linspace(0, region.size - 1, MAX_CANDIDATES).round().astype(int))


def select_trajectory(
    sequence: list[Region],
    sets: list[StepSets],
    spacing: float,
    margin_cap: float,
    smoothness: float,
    times: np.ndarray | None = None,
    velocity_limit: np.ndarray | None = None,
) -> np.ndarray:
    """Postures (P, n) [rad], one per step, continuous in time (unwrapped).

    Args:
        sequence: One region per step, consecutive regions linked.
        sets: The sets of every step (for the preimage samples).
        spacing: Preimage sample spacing [rad].
        margin_cap: :math:`d_{max}` [rad].
        smoothness: :math:`w`.
        times: The steps' instants (P,) [s], for the velocity limits.
        velocity_limit: Joint velocity limits (n,) [rad/s], ``inf`` for
            none; ``None`` (or no finite limit): no step is refused. When
            every choice breaks a limit somewhere, the choice without the
            limits is returned (certification refuses it).
    """
    postures, costs = [], []
    for region in sequence:
        pos = _candidates(region)
        samples = sets[region.step].preimage.postures[region.samples[pos]]
        margin = region.margins(spacing, margin_cap)[pos]
        postures.append(samples)
        costs.append((1.0 - margin / margin_cap) ** 2)
    motions = [
        np.linalg.norm(wrap(b[None, :, :] - a[:, None, :]), axis=2)
        for a, b in zip(postures[:-1], postures[1:])
    ]
    scale = max(float(np.median([m.min() for m in motions])) if motions else 1.0, 1e-6)
    edge_costs = [smoothness * (motion / scale) ** 2 for motion in motions]
    choice = None
    if times is not None and velocity_limit is not None and np.isfinite(velocity_limit).any():
        limited = [
            np.where(_too_fast(a, b, float(t1 - t0), velocity_limit), np.inf, cost)
            for a, b, t0, t1, cost in zip(
                postures[:-1], postures[1:], times[:-1], times[1:], edge_costs, strict=True
            )
        ]
        choice = _cheapest(costs, limited)
    if choice is None:  # no limit, or none of the choices keeps them
        choice = _cheapest(costs, edge_costs)
        assert choice is not None  # finite costs
    path = np.array([postures[k][c] for k, c in enumerate(choice)])
    return np.unwrap(path, axis=0)


def _too_fast(a: np.ndarray, b: np.ndarray, interval: float, limit: np.ndarray) -> np.ndarray:
    """Whether the step from each candidate of ``a`` to each of ``b`` breaks a limit (A, B)."""
    start = np.broadcast_to(a[:, None, :], (len(a), len(b), a.shape[1]))
    end = np.broadcast_to(b[None, :, :], start.shape)
    n = a.shape[1]
    ratios = run_chord_ratios(start.reshape(-1, n), end.reshape(-1, n), interval, limit)
    return np.asarray((ratios > 1.0).any(axis=1).reshape(len(a), len(b)))


def _cheapest(costs: list[np.ndarray], edge_costs: list[np.ndarray]) -> list[int] | None:
    """The candidate per step minimising the node and edge costs; ``None`` if all are infinite."""
    total = costs[0].copy()
    back = []
    for k, edge in enumerate(edge_costs):
        step_cost = total[:, None] + edge
        arg = np.argmin(step_cost, axis=0)
        back.append(arg)
        total = step_cost[arg, np.arange(step_cost.shape[1])] + costs[k + 1]
    if not np.isfinite(total).any():
        return None
    choice = [int(np.argmin(total))]
    for arg in reversed(back):
        choice.append(int(arg[choice[-1]]))
    choice.reverse()
    return choice


def smooth_on_mesh(
    problem: PlanningProblem,
    trajectory: np.ndarray,
    sets: list[StepSets],
    inside: list[np.ndarray] | None = None,
    needed: list[np.ndarray] | None = None,
    iterations: int = 30,
) -> np.ndarray:
    """Smooth a trajectory picked from mesh vertices (r = 2), staying in its regions.

    Each iteration moves every inner posture halfway toward the mean of its
    neighbours in time and projects it back onto :math:`f(\\theta) = p_k`;
    a move is kept only when the new posture is in S itself for every joint
    of ``needed[k]``, the arm may pass it without a failure
    (:attr:`StepSets.passable`), and its four nearest vertices are
    in ``inside[k]`` (the nearest within one spacing), so the trajectory
    stays in its set and off its edge.
    The vertices' slicing makes raw picks step in the sliced joint; this
    removes those steps.

    Args:
        problem: The planning problem.
        trajectory: Postures (P, n) [rad] on the vertices.
        sets: The sets of every step.
        inside: Per step, the vertices (N_k,) the posture must stay among;
            A by default.
        needed: Per step, the joints (n,) whose S the posture must be in;
            all by default.
        iterations: Smoothing passes.

    Returns:
        The smoothed postures (P, n) [rad], unwrapped.
    """
    inside = [s.acceptable for s in sets] if inside is None else inside
    every = np.ones(problem.robot.n, dtype=bool)
    needed = [every] * len(sets) if needed is None else needed
    q = np.array(trajectory, dtype=float)
    for _ in range(iterations):
        target = q.copy()
        target[1:-1] = 0.5 * q[1:-1] + 0.25 * (q[:-2] + q[2:])
        for k in range(1, len(q) - 1):
            moved, ok = project(problem.kmap, target[k : k + 1], problem.targets[k])
            dist, idx = sets[k].preimage.nearest(wrap(moved), k=4)
            within = bool(np.all(inside[k][idx[0]]))  # not at the set's edge
            if ok[0] and dist[0, 0] < problem.spacing and within:
                here = feasible(problem, moved, problem.targets[k])
                if here.in_s[needed[k], 0].all() and here.passable[0]:  # and in S itself
                    q[k] = moved[0]
    return np.unwrap(q, axis=0)
