"""Obstacles of a task: spheres, cylinders, boxes and half-spaces.

One frozen dataclass per kind (:class:`Sphere`, :class:`Cylinder`,
:class:`Box`, :class:`HalfSpace`), registered by its task-file name in
:data:`OBSTACLE_KINDS`. Each is plain data (numbers in the world frame,
metres; picklable, so tasks can be sent to worker processes) and owns
everything that depends on its kind: its task-file keys and their validation,
its coal collision geometry and world placement, its meshcat geometry, and
whether meshes are paired against it through their vertex sets.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

import coal
import numpy as np
import pinocchio as pin

from ..tables import TableReader

if TYPE_CHECKING:
    import meshcat.geometry as mg

__all__ = [
    "Obstacle",
    "Sphere",
    "Cylinder",
    "Box",
    "HalfSpace",
    "OBSTACLE_KINDS",
    "rotation_z_to",
]

#: meshcat draws cylinders along y; this turns its y axis onto z.
_Y_TO_Z = pin.SE3(pin.utils.rotate("x", np.pi / 2), np.zeros(3)).homogeneous


def rotation_z_to(axis: np.ndarray) -> np.ndarray:
    """Rotation matrix that maps the z axis onto the unit vector ``axis``."""
    z = np.array([0.0, 0.0, 1.0])
    v = np.cross(z, axis)
    c = float(np.dot(z, axis))
    sine = float(np.linalg.norm(v))
    if sine < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    # Rodrigues about v / |v| by atan2(|v|, c): stable also when nearly antiparallel
    # (the form I + K + K^2 / (1 + c) divides by 1 + c -> 0 there)
    k = pin.skew(v / sine)
    return np.eye(3) + sine * k + (1.0 - c) * (k @ k)


def _unit(vector: Any) -> np.ndarray:
    vector = np.asarray(vector, dtype=float)
    return vector / np.linalg.norm(vector)


@dataclass(frozen=True)
class Obstacle(ABC):
    """One obstacle, as read from a task file (base of the kinds).

    Attributes:
        name: A name for messages and the viewer.
        kind: The kind's task-file name (class attribute).
        keys: The kind's task-file keys besides ``kind`` and ``name``, each
            with its array shape, or ``None`` for a positive number (class
            attribute, in the order of the fields).
        nonzero_keys: Its vectors that must not be zero (class attribute).
        pairs_with_vertices: Whether a mesh is paired against this kind
            through the point set of its vertices (class attribute; see
            :class:`~ftp.model.collision.CollisionWorld`).
    """

    kind: ClassVar[str]
    keys: ClassVar[dict[str, tuple[int, ...] | None]]
    nonzero_keys: ClassVar[tuple[str, ...]] = ()
    pairs_with_vertices: ClassVar[bool] = False
    name: str = field(default="obstacle", kw_only=True)

    def __post_init__(self) -> None:
        """Store vectors as tuples and numbers as floats (hashable plain data)."""
        for key, shape in self.keys.items():
            value = getattr(self, key)
            plain = float(value) if shape is None else tuple(float(x) for x in value)
            object.__setattr__(self, key, plain)

    @property
    def params(self) -> dict[str, Any]:
        """Its numbers by task-file key (vectors as lists), for messages."""
        values = {key: getattr(self, key) for key in self.keys}
        return {k: list(v) if isinstance(v, tuple) else v for k, v in values.items()}

    @classmethod
    def from_table(cls, table: TableReader, default_name: str) -> Obstacle:
        """Read and validate one obstacle of this kind from a task file.

        Args:
            table: The ``[[obstacles]]`` table (its ``kind`` already read).
            default_name: The name when the table gives none.

        Raises:
            TaskFileError: Naming the dotted field (from ``table``).
        """
        table.reject_unknown({"kind", "name", *cls.keys})
        values: dict[str, Any] = {}
        for key, shape in cls.keys.items():
            if shape is None:
                values[key] = table.number(key, positive=True)
            else:
                values[key] = table.array(key, shape).tolist()
        cls._check(table, values)
        return cls(**values, name=table.string("name", default_name))

    @classmethod
    def _check(cls, table: TableReader, values: dict[str, Any]) -> None:
        """Checks beyond shapes and positive numbers: the non-zero vectors."""
        for key in cls.nonzero_keys:
            if np.linalg.norm(values[key]) < 1e-12:
                raise table.error(key, "must be a non-zero vector")

    def remedy(self, subject: str) -> str:
        """What takes it off a link, for messages: ``"move or shrink <subject>"``.

        Args:
            subject: How the message names it, e.g. ``"obstacle 'post'"``.
        """
        return f"move or shrink {subject}"

    @abstractmethod
    def collision_geometry(self) -> tuple[coal.CollisionGeometry, pin.SE3]:
        """The coal geometry and its placement in the world frame."""

    @abstractmethod
    def meshcat_geometry(self) -> tuple[mg.Geometry, np.ndarray]:
        """A meshcat geometry and its world transform (4, 4), for the viewer."""


@dataclass(frozen=True)
class Sphere(Obstacle):
    """A ball.

    Attributes:
        center: Its center [m], (3,).
        radius: Its radius [m].
    """

    kind: ClassVar[str] = "sphere"
    keys: ClassVar[dict[str, tuple[int, ...] | None]] = {"center": (3,), "radius": None}
    center: tuple[float, ...]
    radius: float

    def collision_geometry(self) -> tuple[coal.CollisionGeometry, pin.SE3]:
        """The coal geometry and its placement in the world frame."""
        center = np.asarray(self.center, dtype=float)
        return coal.Sphere(float(self.radius)), pin.SE3(np.eye(3), center)

    def meshcat_geometry(self) -> tuple[mg.Geometry, np.ndarray]:
        """A meshcat geometry and its world transform (4, 4), for the viewer."""
        import meshcat.geometry as mg

        center = np.asarray(self.center, dtype=float)
        return mg.Sphere(float(self.radius)), pin.SE3(np.eye(3), center).homogeneous


@dataclass(frozen=True)
class Cylinder(Obstacle):
    """A solid cylinder.

    Attributes:
        center: The center of its axis segment [m], (3,).
        radius: Its radius [m].
        axis: Direction of its axis, (3,), any non-zero length.
        length: Length of its axis segment [m].
    """

    kind: ClassVar[str] = "cylinder"
    keys: ClassVar[dict[str, tuple[int, ...] | None]] = {
        "center": (3,),
        "radius": None,
        "axis": (3,),
        "length": None,
    }
    center: tuple[float, ...]
    radius: float
    axis: tuple[float, ...]
    length: float
    nonzero_keys: ClassVar[tuple[str, ...]] = ("axis",)

    def _placement(self) -> pin.SE3:
        return pin.SE3(rotation_z_to(_unit(self.axis)), np.asarray(self.center, dtype=float))

    def collision_geometry(self) -> tuple[coal.CollisionGeometry, pin.SE3]:
        """The coal geometry and its placement in the world frame."""
        geom = coal.Cylinder(float(self.radius), float(self.length))
        return geom, self._placement()

    def meshcat_geometry(self) -> tuple[mg.Geometry, np.ndarray]:
        """A meshcat geometry and its world transform (4, 4), for the viewer."""
        import meshcat.geometry as mg

        geom = mg.Cylinder(float(self.length), float(self.radius))
        return geom, self._placement().homogeneous @ _Y_TO_Z


@dataclass(frozen=True)
class Box(Obstacle):
    """An axis-aligned box.

    Attributes:
        center: Its center [m], (3,).
        size: Its edge lengths along x, y, z [m], (3,).
    """

    kind: ClassVar[str] = "box"
    keys: ClassVar[dict[str, tuple[int, ...] | None]] = {"center": (3,), "size": (3,)}
    center: tuple[float, ...]
    size: tuple[float, ...]
    nonzero_keys: ClassVar[tuple[str, ...]] = ("size",)

    @classmethod
    def _check(cls, table: TableReader, values: dict[str, Any]) -> None:
        """The size must be non-zero, and every edge length positive."""
        super()._check(table, values)
        if min(values["size"]) <= 0:
            raise table.error("size", "must be positive")

    def collision_geometry(self) -> tuple[coal.CollisionGeometry, pin.SE3]:
        """The coal geometry and its placement in the world frame."""
        size = np.asarray(self.size, dtype=float)
        geom = coal.Box(float(size[0]), float(size[1]), float(size[2]))
        return geom, pin.SE3(np.eye(3), np.asarray(self.center, dtype=float))

    def meshcat_geometry(self) -> tuple[mg.Geometry, np.ndarray]:
        """A meshcat geometry and its world transform (4, 4), for the viewer."""
        import meshcat.geometry as mg

        pose = pin.SE3(np.eye(3), np.asarray(self.center, dtype=float)).homogeneous
        return mg.Box(list(self.size)), pose


@dataclass(frozen=True)
class HalfSpace(Obstacle):
    """Everything on one side of a plane.

    Meshes are paired against it through the point sets of their vertices:
    whether, and by how much, a set of points lies beyond a plane depends on
    its extreme vertex only, so the answer is the mesh's, and coal finds it
    without walking the mesh's bounding-volume tree.

    Attributes:
        point: A point of the plane [m], (3,).
        normal: The plane's normal, (3,), any non-zero length; the solid is on
            the side opposite the normal.
    """

    kind: ClassVar[str] = "halfspace"
    keys: ClassVar[dict[str, tuple[int, ...] | None]] = {"point": (3,), "normal": (3,)}
    pairs_with_vertices: ClassVar[bool] = True
    point: tuple[float, ...]
    normal: tuple[float, ...]
    nonzero_keys: ClassVar[tuple[str, ...]] = ("normal",)

    def remedy(self, subject: str) -> str:
        """What takes it off a link: a half-space is moved (its point, against its normal).

        ``"move <subject> (a half-space: lower its point)"`` when its normal
        points up (a table), ``raise`` when it points down, else ``move its
        point against its normal``; it cannot be shrunk.

        Args:
            subject: How the message names it, e.g. ``"obstacle 'table'"``.
        """
        up = float(_unit(self.normal)[2])
        if up > 0.9:
            how = "lower its point"
        elif up < -0.9:
            how = "raise its point"
        else:
            how = "move its point against its normal"
        return f"move {subject} (a half-space: {how})"

    def collision_geometry(self) -> tuple[coal.CollisionGeometry, pin.SE3]:
        """The coal geometry and its placement in the world frame."""
        normal = _unit(self.normal)
        offset = float(normal @ np.asarray(self.point, dtype=float))
        return coal.Halfspace(normal, offset), pin.SE3.Identity()

    def meshcat_geometry(self) -> tuple[mg.Geometry, np.ndarray]:
        """A slab on the solid side of the plane and its world transform (4, 4)."""
        import meshcat.geometry as mg

        normal = _unit(self.normal)
        thickness = 0.01  # [m] drawn as a slab on the solid side of the plane
        point = np.asarray(self.point, dtype=float)
        pose = pin.SE3(rotation_z_to(normal), point - normal * thickness / 2)
        return mg.Box([2.0, 2.0, thickness]), pose.homogeneous


#: The obstacle classes by their task-file ``kind``.
OBSTACLE_KINDS: dict[str, type[Obstacle]] = {
    cls.kind: cls for cls in (Sphere, Cylinder, Box, HalfSpace)
}
