"""Preimages of path points: self-motion manifolds with their topology.

Every preimage implements :class:`Preimage` (module :mod:`ftp.preimage.base`):
polylines (:class:`PreimagePolyline`) for r = 1, triangle meshes
(:class:`PreimageMesh`) for r = 2.
"""

from .base import Landing, Location, Nearest, Preimage, RegionSamples
from .mesh import PreimageMesh
from .polyline import PreimagePolyline
from .slicing import SlicedMesh, find_preimage_mesh
from .tracing import (
    ErrorJacobian,
    ForwardMap,
    KinematicMap,
    Projection,
    continue_preimage,
    find_preimage,
    project,
)

#: Former name of the union of the preimage kinds; now the base class.

__all__ = [
    "Preimage",
    "PreimagePolyline",
    "PreimageMesh",
    "Location",
    "Nearest",
    "Landing",
    "RegionSamples",
    "SlicedMesh",
    "find_preimage_mesh",
    "ErrorJacobian",
    "ForwardMap",
    "KinematicMap",
    "Projection",
    "project",
    "find_preimage",
    "continue_preimage",
]
