"""Local maximisation of the failure-tolerance measure kfm (the paper's eq. 10).

.. math::

    k_{fm}(\\theta) = \\min_f \\sigma_{min}\\big({}^f J(\\theta)\\big),

the smallest singular value over the Jacobians with one column f removed: how
far the worst single-joint failure leaves the arm from a singularity. Its
gradient is taken by central finite differences (2n batched kinematic
evaluations, cheaper here than the SVD derivative for n <= 7), and climbed in
the null space of the task Jacobian.
"""

from __future__ import annotations

import numpy as np

from ..preimage import KinematicMap
from ..resolution import smallest_singular_values
from ..task import Task
from .integrate import follow_path

__all__ = ["kfm", "kfm_gradient", "kfm_ascent"]


def kfm(kmap: KinematicMap, q_batch: np.ndarray, target: np.ndarray) -> np.ndarray:
    """:math:`k_{fm}` of each posture (N,) [m/rad]."""
    _, jac = kmap.error_and_jacobian(np.atleast_2d(q_batch), target)
    reduced = [smallest_singular_values(np.delete(jac, f, axis=2)) for f in range(kmap.n)]
    return np.asarray(np.min(reduced, axis=0))


def kfm_gradient(
    kmap: KinematicMap, q: np.ndarray, target: np.ndarray, step: float = 1e-5
) -> np.ndarray:
    """:math:`\\nabla k_{fm}` (n,) at one posture, by central differences [m/rad^2]."""
    offsets = np.eye(kmap.n) * step
    values = kfm(kmap, np.vstack([q + offsets, q - offsets]), target)
    return np.asarray((values[: kmap.n] - values[kmap.n :]) / (2 * step))


def kfm_ascent(task: Task, start: np.ndarray, gain: float = 20.0) -> np.ndarray:
    """The trajectory kfm ascent makes from ``start`` (P, n) [rad].

    Args:
        task: The task.
        start: Start posture on the preimage of the first path point.
        gain: Null-space gain on the gradient [1/s per m/rad^2].
    """
    robot = task.build_robot()
    kmap = KinematicMap(robot.chain, robot.space)
    target = np.asarray(task.path.position(0.0))  # the Jacobian does not depend on it

    def drive(q: np.ndarray) -> np.ndarray:
        return kfm_gradient(kmap, q, target)

    return follow_path(task, start, drive, gain)
