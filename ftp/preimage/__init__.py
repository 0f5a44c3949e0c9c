"""Preimages of path points: self-motion manifolds with their topology."""

from .mesh import PreimageMesh, find_preimage_mesh
from .polyline import Preimage, wrap
from .tracing import KinematicMap, continue_preimage, find_preimage, project

AnyPreimage = Preimage | PreimageMesh

__all__ = [
    "Preimage",
    "PreimageMesh",
    "AnyPreimage",
    "find_preimage_mesh",
    "KinematicMap",
    "wrap",
    "project",
    "find_preimage",
    "continue_preimage",
]
