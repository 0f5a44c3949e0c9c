"""The alternatives the paper compares with (Section 7), as trajectories.

Each baseline returns a joint trajectory (P, n) [rad] at the task's steps, in
the format of ``ftp plan``, so that :func:`ftp.verification.verify_trajectory`
judges them all the same way.

- :func:`pseudo_inverse` — least-norm (damped) control from a start posture.
- :func:`kfm_ascent` — local maximisation of the failure-tolerance measure
  kfm (Lewis & Maciejewski, the paper's ref. [6], eq. 10) in the null space.
- :func:`bounding_box` — keep the posture inside the intersection of the
  bounding boxes of the preimages of the path points (ref. [7]).
"""

from .bounding_box import BoxCounterexample, bounding_box, figure14_search, preimage_box
from .kfm import kfm, kfm_ascent, kfm_gradient
from .pseudo_inverse import pseudo_inverse

__all__ = [
    "BoxCounterexample",
    "bounding_box",
    "figure14_search",
    "kfm",
    "kfm_ascent",
    "kfm_gradient",
    "preimage_box",
    "pseudo_inverse",
]
