"""The alternatives the paper compares with (Section 7), as trajectories.

Each baseline takes the :class:`~ftp.planner.PlanningProblem` (the robot is
built once per command) and returns a joint trajectory (P, n) [rad] at the
task's steps, in the format of ``ftp plan``, so that
:func:`ftp.execution.verification.verify_trajectory` judges them all the same way. All
of them are integrated by the one :class:`~ftp.execution.control.Executor`, with the
null-space direction z of eq. (8) replaced by their own drive:

.. math::

    \\dot\\theta = J^*(\\dot p + \\alpha (p - x)) + \\beta (I - J^* J)\\, z(\\theta).

- :func:`pseudo_inverse` — least-norm (damped) control from a start posture.
- :func:`kfm_ascent` — local maximisation of the failure-tolerance measure
  kfm (Lewis & Maciejewski, the paper's ref. [6], eq. 10) in the null space.
- :func:`bounding_box` — keep the posture inside the intersection of the
  bounding boxes of the preimages of the path points (ref. [7]).
"""

from .bounding_box import (
    BoxCounterexample,
    BoxTrajectory,
    PreimageBox,
    bounding_box,
    figure14_search,
    preimage_box,
)
from .kfm import kfm, kfm_ascent, kfm_gradient
from .pseudo_inverse import pseudo_inverse

__all__ = [
    "BoxCounterexample",
    "BoxTrajectory",
    "PreimageBox",
    "bounding_box",
    "figure14_search",
    "kfm",
    "kfm_ascent",
    "kfm_gradient",
    "preimage_box",
    "pseudo_inverse",
]
