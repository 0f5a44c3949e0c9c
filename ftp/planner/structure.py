"""Structural diagnosis: joints whose failure no path can tolerate, for any posture.

A locked joint leaves the reduced arm with ``n - 1`` columns of the task
Jacobian. If those columns span fewer than ``m`` task directions at every
posture, the reduced arm cannot follow any path in that space near any
posture: no fault-tolerant trajectory exists for any task in the space,
whatever the path, obstacles or sampling. This is checked over
:data:`POSTURES` random postures within the limits (seeded): a joint is
*structurally intolerable* when the reduced Jacobian's rank is below ``m``
at every one of them (its smallest singular value below :data:`SIGMA_FLOOR`,
relative to the largest when that exceeds 1). The number of lost
directions is ``m`` minus the largest rank seen.

An iiwa-like arm (spherical shoulder, elbow, spherical wrist) with a pose
task is the classic case: with the elbow locked the distance from shoulder
to wrist is fixed, so one task direction is lost everywhere.

Each such joint is one :class:`~ftp.planner.verdict.StructuralLoss` (its
sentence: :func:`~ftp.planner.verdict.structural_message`).
"""

from __future__ import annotations

import time
from typing import NamedTuple

import numpy as np

from ..model.robot import Robot
from .verdict import StructuralLoss

__all__ = ["POSTURES", "SIGMA_FLOOR", "SEED", "Structure", "check_structure", "structural_losses"]

#: Random postures the check looks at.
POSTURES = 200
#: Singular values below this (times the largest, when that exceeds 1) count as zero.
SIGMA_FLOOR = 1e-9
#: Seed of the postures.
SEED = 13


def structural_losses(
    robot: Robot, postures: int = POSTURES, seed: int = SEED
) -> list[StructuralLoss]:
    """The joints whose failure is structurally intolerable in the robot's task space.

    Args:
        robot: The arm, its limits and task space.
        postures: Random postures within the limits to examine.
        seed: Their seed.

    Returns:
        One :class:`StructuralLoss` per such joint, in joint order (empty
        when every failure can be tolerated somewhere).
    """
    lower, upper = robot.lower.copy(), robot.upper.copy()
    bad = ~(np.isfinite(lower) & np.isfinite(upper) & (upper > lower))
    lower[bad], upper[bad] = -np.pi, np.pi
    rng = np.random.default_rng(seed)
    q_batch = rng.uniform(lower, upper, size=(postures, robot.n))
    state = robot.chain.evaluate(q_batch, jacobian=True)
    jac = robot.space.jacobian(state.jacobian_world, state.tip_rotation_world)
    m = jac.shape[1]
    out = []
    for j, name in enumerate(robot.joint_names):
        sigma = np.linalg.svd(np.delete(jac, j, axis=2), compute_uv=False)  # (N, min(m, n-1))
        full = np.zeros((postures, m))
        full[:, : sigma.shape[1]] = sigma
        floor = SIGMA_FLOOR * np.maximum(full[:, :1], 1.0)
        rank = int((full > floor).sum(axis=1).max(initial=0))
        if rank < m:
            out.append(
                StructuralLoss(name, m - rank, postures, float(full[:, -1].max()), robot.space.name)
            )
    return out


class Structure(NamedTuple):
    """The structural check of a robot, done once and passed on.

    Attributes:
        losses: The structurally intolerable joints (:func:`structural_losses`).
        elapsed_s: Time the check took [s].
    """

    losses: list[StructuralLoss]
    elapsed_s: float


def check_structure(robot: Robot) -> Structure:
    """:func:`structural_losses` of ``robot``, timed."""
    clock = time.perf_counter()
    losses = structural_losses(robot)
    return Structure(losses, time.perf_counter() - clock)
