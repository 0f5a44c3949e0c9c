"""Preimages of path points: self-motion manifolds with their topology."""

from .polyline import Preimage, wrap
from .tracing import KinematicMap, continue_preimage, find_preimage, project

__all__ = [
    "Preimage",
    "KinematicMap",
    "wrap",
    "project",
    "find_preimage",
    "continue_preimage",
]
