"""Compact visual meshes for the meshcat viewer: binary, decimated, coloured, loaded once.

A saved viewer page carries every mesh it shows. Sent as Pinocchio sends them (a
COLLADA file's XML text, a second time for the collision group, and again for
the ghost arm), one UR10 made a 25 MB page. Here each mesh file is read once
(cached by path), its triangles reduced by quadric decimation
(``fast_simplification``: each collapse of an edge :math:`(v_1, v_2)` to a point
:math:`\\bar v` minimises :math:`\\bar v^T (Q_1 + Q_2) \\bar v`, with :math:`Q_i` the
sum of the squared-distance quadrics of the planes of the triangles around
:math:`v_i`), each material part on its own so that colours keep to their
parts, and packed as binary three.js buffers: float32 positions, one uint8 RGB
colour per vertex (the COLLADA file's material colours, as Pinocchio's viewer
shows them) and uint16 indices when the vertices allow. The per-frame animation
then only moves these meshes (:mod:`ftp.viz.viewer`).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import fast_simplification
import meshcat.geometry as mg
import numpy as np
import trimesh
import umsgpack

__all__ = ["MAX_FACES", "CompactMesh", "CompactMeshGeometry", "load_compact_mesh"]

#: Triangles aimed at for one mesh file (a UR10 link has up to 37 000; 3 000
#: still show its shape and colours at a viewer's scale). The decimator keeps
#: more where a part has many open edges: a UR5 shoulder's 13 492 become 4 094.
MAX_FACES = 3000

_UINT8, _UINT16, _UINT32, _FLOAT32 = 0x12, 0x14, 0x16, 0x17  # meshcat's msgpack type codes


@dataclass(frozen=True)
class CompactMesh:
    """A triangle mesh ready for the viewer, in its file's frame (no scale applied).

    Attributes:
        vertices: Positions (V, 3) float32 [file units, m for URDF meshes].
        faces: Vertex indices (F, 3) uint32, counter-clockwise seen from outside.
        colors: RGB (V, 3) uint8 of each vertex (its material's), or ``None``
            for one colour given by the material (a URDF colour, the ghost's).
        source_faces: Triangles in the file before decimation.
    """

    vertices: np.ndarray
    faces: np.ndarray
    colors: np.ndarray | None
    source_faces: int

    @property
    def nbytes(self) -> int:
        """Bytes of the packed buffers (positions, colours, indices as sent)."""
        index = 2 if len(self.vertices) <= 0xFFFF else 4
        colors = 0 if self.colors is None else self.colors.size
        return int(self.vertices.size * 4 + colors + self.faces.size * index)


def _part_color(mesh: trimesh.Trimesh) -> np.ndarray:
    """The RGB (3,) uint8 of one material part of a loaded file (grey without one)."""
    visual = mesh.visual
    material = getattr(visual, "material", None)
    color = getattr(material, "main_color", None)
    if color is None:
        color = getattr(visual, "main_color", None)
    if color is None:
        return np.array([200, 200, 200], dtype=np.uint8)
    return np.asarray(color, dtype=np.uint8)[:3]


def _decimated(vertices: np.ndarray, faces: np.ndarray, keep: int) -> tuple[np.ndarray, np.ndarray]:
    """Quadric decimation of one part toward ``keep`` triangles (unchanged if fewer)."""
    if len(faces) <= keep or len(faces) < 8:
        return vertices, faces
    points, triangles = fast_simplification.simplify(
        np.asarray(vertices, dtype=np.float32), np.asarray(faces, dtype=np.int64), target_count=keep
    )
    if len(triangles) == 0:  # a part too thin to decimate: kept whole
        return vertices, faces
    return np.asarray(points), np.asarray(triangles)


@functools.lru_cache(maxsize=64)
def load_compact_mesh(
    path: str, max_faces: int = MAX_FACES, file_colors: bool = True
) -> CompactMesh:
    """Read a mesh file once, decimate it toward ``max_faces`` triangles, keep its colours.

    The budget is shared among the file's material parts in proportion to
    their triangles (each keeps at least 12, or all it has), so a small
    coloured part survives beside a large one.

    Args:
        path: The mesh file (COLLADA, STL, OBJ... anything ``trimesh`` reads).
        max_faces: Triangles to aim at over all parts (see :data:`MAX_FACES`).
        file_colors: Colour the vertices by the file's materials (a COLLADA
            file's; Pinocchio's viewer shows those unless the URDF overrides
            them); ``False`` leaves the colour to the material.

    Returns:
        The :class:`CompactMesh`.

    Raises:
        ValueError: If the file holds no triangles.
    """
    scene = trimesh.load(Path(path), force="scene")
    assert isinstance(scene, trimesh.Scene)
    parts = [m for m in scene.dump() if isinstance(m, trimesh.Trimesh) and len(m.faces)]
    if not parts:
        raise ValueError(f"{path}: no triangles")
    total = sum(len(m.faces) for m in parts)
    vertices, faces, colors = [], [], []
    offset = 0
    for part in parts:
        part.merge_vertices(merge_tex=True, merge_norm=True)  # one vertex per position
        keep = max(12, int(round(max_faces * len(part.faces) / total)))
        v, f = _decimated(part.vertices, part.faces, keep)
        vertices.append(np.asarray(v, dtype=np.float32))
        faces.append(np.asarray(f, dtype=np.uint32) + offset)
        colors.append(np.tile(_part_color(part), (len(v), 1)))
        offset += len(v)
    return CompactMesh(
        vertices=np.concatenate(vertices),
        faces=np.concatenate(faces),
        colors=np.concatenate(colors) if file_colors else None,
        source_faces=total,
    )


def _packed(array: np.ndarray, code: int, type_name: str, item_size: int, normalized: bool) -> Any:
    return {
        "itemSize": item_size,
        "type": type_name,
        "array": umsgpack.Ext(code, np.ascontiguousarray(array).tobytes()),
        "normalized": normalized,
    }


class CompactMeshGeometry(mg.Geometry):
    """A :class:`CompactMesh` as a three.js ``BufferGeometry`` (normals made by the viewer).

    Args:
        mesh: The mesh.
        colors: Send its vertex colours (``False`` for a one-colour copy such
            as the ghost arm).
    """

    def __init__(self, mesh: CompactMesh, colors: bool = True) -> None:
        super().__init__()
        self.mesh = mesh
        self.colors = colors and mesh.colors is not None

    def lower(self, object_data: Any) -> dict[str, Any]:
        """The geometry's three.js JSON (binary arrays as msgpack extensions)."""
        mesh = self.mesh
        attributes = {
            "position": _packed(
                mesh.vertices.astype(np.float32), _FLOAT32, "Float32Array", 3, False
            )
        }
        if self.colors:
            assert mesh.colors is not None
            attributes["color"] = _packed(mesh.colors, _UINT8, "Uint8Array", 3, True)
        if len(mesh.vertices) <= 0xFFFF:
            index = _packed(mesh.faces.astype(np.uint16), _UINT16, "Uint16Array", 1, False)
        else:
            index = _packed(mesh.faces.astype(np.uint32), _UINT32, "Uint32Array", 1, False)
        return {
            "uuid": self.uuid,
            "type": "BufferGeometry",
            "data": {"attributes": attributes, "index": index},
        }
