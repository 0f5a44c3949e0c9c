"""Obstacles of a task: spheres, cylinders, boxes and half-spaces.

Each obstacle is plain data (kind and numbers, in the world frame, metres) and
becomes a coal collision geometry with a placement when the robot is built.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import coal
import numpy as np
import pinocchio as pin

__all__ = ["Obstacle", "OBSTACLE_KINDS"]

OBSTACLE_KINDS = ("sphere", "cylinder", "box", "halfspace")


def rotation_z_to(axis: np.ndarray) -> np.ndarray:
    """Rotation matrix that maps the z axis onto the unit vector ``axis``."""
    z = np.array([0.0, 0.0, 1.0])
    v = np.cross(z, axis)
    c = float(np.dot(z, axis))
    if np.linalg.norm(v) < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    k = pin.skew(v)
    return np.eye(3) + k + k @ k / (1.0 + c)


@dataclass(frozen=True)
class Obstacle:
    """One obstacle, as read from a task file.

    Attributes:
        kind: One of :data:`OBSTACLE_KINDS`.
        params: Its numbers: ``sphere`` center, radius; ``cylinder`` center,
            radius, axis, length; ``box`` center, size; ``halfspace`` point,
            normal (the solid is on the side opposite the normal).
        name: A name for messages and the viewer.
    """

    kind: str
    params: dict[str, Any] = field(default_factory=dict)
    name: str = "obstacle"

    def collision_geometry(self) -> tuple[coal.CollisionGeometry, pin.SE3]:
        """The coal geometry and its placement in the world frame."""
        p = {k: np.asarray(v, dtype=float) for k, v in self.params.items()}
        if self.kind == "sphere":
            return coal.Sphere(float(p["radius"])), pin.SE3(np.eye(3), p["center"])
        if self.kind == "cylinder":
            axis = p["axis"] / np.linalg.norm(p["axis"])
            geom = coal.Cylinder(float(p["radius"]), float(p["length"]))
            return geom, pin.SE3(rotation_z_to(axis), p["center"])
        if self.kind == "box":
            size = p["size"]
            geom = coal.Box(float(size[0]), float(size[1]), float(size[2]))
            return geom, pin.SE3(np.eye(3), p["center"])
        normal = p["normal"] / np.linalg.norm(p["normal"])
        offset = float(normal @ p["point"])
        return coal.Halfspace(normal, offset), pin.SE3.Identity()

    def contains(self, points_world: np.ndarray) -> np.ndarray:
        """Whether world points (N, 3) lie inside the solid (for tests, plots)."""
        p = {k: np.asarray(v, dtype=float) for k, v in self.params.items()}
        x = np.atleast_2d(points_world)
        if self.kind == "sphere":
            return np.linalg.norm(x - p["center"], axis=1) <= p["radius"]
        if self.kind == "cylinder":
            axis = p["axis"] / np.linalg.norm(p["axis"])
            rel = x - p["center"]
            along = rel @ axis
            radial = np.linalg.norm(rel - np.outer(along, axis), axis=1)
            return (np.abs(along) <= p["length"] / 2) & (radial <= p["radius"])
        if self.kind == "box":
            return np.all(np.abs(x - p["center"]) <= p["size"] / 2, axis=1)
        normal = p["normal"] / np.linalg.norm(p["normal"])
        return (x - p["point"]) @ normal <= 0.0
