"""The collision world of an arm: its coal geometry, the obstacles and the pairs checked.

:class:`CollisionWorld` owns a copy of the arm's collision model with the
obstacles added to it, and answers, for one posture or a batch ``Q`` of shape
``(N, n)``, whether the arm touches itself or an obstacle, and how far it is
from the obstacles. It is the only place that builds collision pairs and sets
their margins; this state lives on this object, never on ``pin.Model``.

Collision pairs are of two kinds. *Self pairs* (link against link of the arm)
come with the collision model: an arm with an SRDF gets every pair of
geometries on different links minus the pairs its SRDF disables (adjacent
links, pairs that never touch); a URDF or xacro arm without one gets the
pairs a setup assistant would keep (see :mod:`ftp.model.self_collision` and
:mod:`ftp.model.loaders`, which records where they came from in
:attr:`CollisionWorld.self_pairs_origin`). *Obstacle pairs* (every robot geometry against every
obstacle) are added here. The security margin ``clearance`` applies to
obstacle pairs only; self pairs use margin 0.

At most :data:`MAX_OBSTACLES` obstacles: Pinocchio's
``GeometryModel.addGeometryObject`` (4.1) resizes the model's
geometries-by-geometries pair table on every call, so adding N obstacles
costs O(N^3) (measured: 1,000 in 1.2 s, 2,000 in 15 s, 3,000 in 27 s), and
its ``appendModel`` (the one bulk alternative) crashes on a geometry-only
model. 1,000 obstacles load in about a second.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from ..exceptions import FtpError
from ..kernels import thread_count
from .kinematics import check_batch
from .obstacles import Obstacle

__all__ = ["CollisionWorld", "FixedContact", "MAX_OBSTACLES"]

#: Most obstacles a collision world takes (their loading is cubic, see above).
MAX_OBSTACLES = 1000


#: Postures per thread below which a batch's collisions stay on one thread
#: (a posture costs microseconds in coal: far more than a kernel row).
COLLISION_ROWS = 64


@dataclass(frozen=True)
class FixedContact:
    """A link no joint moves that touches an obstacle, or comes within the clearance.

    Attributes:
        link: The link (frame) its geometry hangs on.
        geometry: The geometry's name.
        obstacle: The obstacle's index in :attr:`CollisionWorld.obstacles`.
        inside: Whether the geometry penetrates the obstacle (not only comes
            within the clearance).
    """

    link: str
    geometry: str
    obstacle: int
    inside: bool


class CollisionWorld:
    """An arm's collision geometry, its obstacles and the pairs checked between them.

    Args:
        model: Pinocchio kinematic model of the arm (revolute joints only).
        collision_model: Its collision geometry (coal through Pinocchio); it is
            copied, the copy gets the obstacles.
        obstacles: Obstacles the links must not touch.
        clearance: Security margin added to every robot-obstacle pair [m]
            (self pairs use margin 0).
        self_pairs_origin: Where the self pairs came from, for ``ftp info``.

    The collision pairs already in ``collision_model`` are taken as the arm's
    self-collision pairs (margin 0); one pair per robot geometry and obstacle
    is added to them (margin ``clearance``).

    Raises:
        FtpError: If there are more than :data:`MAX_OBSTACLES` obstacles.

    Attributes:
        model: The kinematic model (shared, not modified).
        data: Pinocchio data of ``model`` used by the single-posture queries.
        obstacles: The obstacles.
        clearance: The margin of the robot-obstacle pairs [m].
        collision_model: The arm's geometry, then the obstacles, then the
            vertex-set twins of the arm's meshes (when a half-space is present).
        collision_data: Its data, with the pairs' margins set.
        self_pairs_origin: Where the self pairs came from, for ``ftp info``.
    """

    def __init__(
        self,
        model: pin.Model,
        collision_model: pin.GeometryModel,
        obstacles: Sequence[Obstacle] = (),
        clearance: float = 0.0,
        self_pairs_origin: str = "given with the collision model",
    ) -> None:
        if len(obstacles) > MAX_OBSTACLES:
            raise FtpError(
                f"{len(obstacles)} obstacles: at most {MAX_OBSTACLES} are supported "
                "(loading them costs the cube of their number)"
            )
        self.model = model
        self.data = model.createData()
        self.obstacles = list(obstacles)
        self.clearance = float(clearance)
        self.collision_model = collision_model.copy()
        self._robot_geometry_count = len(self.collision_model.geometryObjects)
        self._self_pair_count = len(self.collision_model.collisionPairs)
        self._twin_of: dict[int, int] = {}
        self._obstacle_of: dict[int, int] = {}  # geometry index -> obstacle index
        self._add_obstacles()
        self.collision_data = self.collision_model.createData()
        self._set_margins(self.collision_data)
        self._pool: pin.GeometryPool | None = None
        self._distance: tuple[pin.GeometryModel, pin.GeometryData] | None = None
        self.self_pairs_origin = self_pairs_origin

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.model.nq)

    # -- pairs ----------------------------------------------------------------

    @property
    def self_collision_pairs(self) -> list[tuple[str, str]]:
        """Names of the geometry pairs checked for self-collision (margin 0)."""
        return [self.pair_names(i) for i in range(self._self_pair_count)]

    @property
    def obstacle_collision_pairs(self) -> list[tuple[str, str]]:
        """Names of the robot-obstacle geometry pairs (margin ``clearance``)."""
        count = len(self.collision_model.collisionPairs)
        return [self.pair_names(i) for i in range(self._self_pair_count, count)]

    def pair_names(self, index: int) -> tuple[str, str]:
        """Geometry names of pair ``index`` (a mesh's vertex twin by the mesh's name)."""
        pair = self.collision_model.collisionPairs[index]
        objects = self.collision_model.geometryObjects
        first = self._twin_of.get(pair.first, pair.first)
        second = self._twin_of.get(pair.second, pair.second)
        return objects[first].name, objects[second].name

    # -- single posture -------------------------------------------------------

    def in_collision(self, q: np.ndarray) -> bool:
        """Whether posture ``q`` touches itself or an obstacle (coal).

        Self pairs count with margin 0, robot-obstacle pairs with the
        ``clearance``.
        """
        q = check_batch("q", q, self.n)[0]
        return bool(
            pin.computeCollisions(
                self.model,
                self.data,
                self.collision_model,
                self.collision_data,
                q,
                True,
            )
        )

    def obstacle_distance(self, q: np.ndarray) -> float:
        """Smallest distance between a link and an obstacle [m] (inf if none).

        Only robot-obstacle pairs count (not self pairs); the ``clearance`` is
        not subtracted. Negative when a link penetrates an obstacle.
        """
        q = check_batch("q", q, self.n)[0]
        pairs = range(self._self_pair_count, len(self.collision_model.collisionPairs))
        if not pairs:
            return float("inf")
        pin.updateGeometryPlacements(
            self.model, self.data, self.collision_model, self.collision_data, q
        )
        return float(
            min(
                pin.computeDistance(self.collision_model, self.collision_data, i).min_distance
                for i in pairs
            )
        )

    def fixed_contacts(self) -> list[FixedContact]:
        """The links no joint moves that touch an obstacle or come within the clearance.

        A geometry fixed to the world (its parent joint is the universe: its
        link hangs on the base, directly or through fixed joints) is where
        it is at every posture, so one posture (the neutral one) decides
        whether it collides, and then every posture does. Each robot-obstacle
        pair of such a geometry is checked with the clearance as margin, and
        a hit again with margin 0 (inside, or only within the clearance).

        Returns:
            One :class:`FixedContact` per (link, obstacle) found, in the order
            of the obstacles.
        """
        objects = self.collision_model.geometryObjects
        pairs = self.collision_model.collisionPairs
        fixed = []
        for index in range(self._self_pair_count, len(pairs)):
            pair = pairs[index]
            robot_id, obstacle_id = pair.first, pair.second
            if robot_id in self._obstacle_of:
                robot_id, obstacle_id = obstacle_id, robot_id
            if objects[robot_id].parentJoint == 0:
                fixed.append((index, robot_id, self._obstacle_of[obstacle_id]))
        if not fixed:
            return []
        gdata = self.collision_model.createData()
        pin.updateGeometryPlacements(
            self.model, self.data, self.collision_model, gdata, pin.neutral(self.model)
        )
        near, touching = coal.CollisionRequest(), coal.CollisionRequest()
        near.security_margin = self.clearance
        found: dict[tuple[str, int], FixedContact] = {}
        for index, robot_id, obstacle in fixed:
            if not pin.computeCollision(self.collision_model, gdata, index, near):
                continue
            inside = bool(pin.computeCollision(self.collision_model, gdata, index, touching))
            source = objects[self._twin_of.get(robot_id, robot_id)]
            frame = int(source.parentFrame)
            link = self.model.frames[frame].name if frame > 0 else source.name
            known = found.get((link, obstacle))
            if known is None or (inside and not known.inside):
                found[(link, obstacle)] = FixedContact(link, source.name, obstacle, inside)
        return list(found.values())

    # -- batches --------------------------------------------------------------

    def obstacle_distances(self, q_batch: np.ndarray) -> np.ndarray:
        """Smallest distance (N,) between a moving link and an obstacle, per posture [m].

        As :meth:`obstacle_distance` (robot-obstacle pairs only, the
        ``clearance`` not subtracted, negative in penetration, ``inf``
        without any), but without the geometries fixed to the world (a base
        on the table is as far from it in every posture, and would hide what
        the arm's motion does), with each mesh replaced by its convex hull (a
        lower bound, exact against a half-space: see :meth:`_distance_world`),
        and in one ``pin.computeDistances`` call per posture: coal does the
        loop over the pairs and returns the closest.
        """
        q_batch = check_batch("Q", q_batch, self.n)
        out = np.full(len(q_batch), np.inf)
        pairs = self.collision_model.collisionPairs
        if len(pairs) == self._self_pair_count or len(q_batch) == 0:
            return out
        if self._distance is None:
            self._distance = self._distance_world()
        geometry, gdata = self._distance
        if not any(gdata.activeCollisionPairs):
            return out
        results = gdata.distanceResults
        for row, q in enumerate(q_batch):
            closest = pin.computeDistances(self.model, self.data, geometry, gdata, q)
            out[row] = results[closest].min_distance
        return out

    def _distance_world(self) -> tuple[pin.GeometryModel, pin.GeometryData]:
        """The geometry :meth:`obstacle_distances` measures: meshes as their convex hulls.

        Coal's distance from a triangle mesh to a box takes milliseconds (7.7 ms
        a posture on the xArm7), from its convex hull microseconds. The hull
        encloses the mesh, so the distance is a lower bound of the mesh's
        (equal for a half-space, whose nearest point is a vertex, and for
        shapes that are convex already). Self pairs and pairs fixed to the
        world are deactivated.
        """
        source = self.collision_model
        geometry = pin.GeometryModel()
        for obj in source.geometryObjects:
            shape = obj.geometry
            if isinstance(shape, coal.BVHModelBase) and shape.num_vertices >= 4:
                shape.buildConvexHull(False, "Qt")  # the mesh itself is left as it is
                shape = shape.convex
            geometry.addGeometryObject(
                pin.GeometryObject(obj.name, obj.parentJoint, obj.parentFrame, obj.placement, shape)
            )
        for pair in source.collisionPairs:
            geometry.addCollisionPair(pair)
        gdata = geometry.createData()
        objects = source.geometryObjects
        for index, pair in enumerate(source.collisionPairs):
            moving = objects[pair.first].parentJoint or objects[pair.second].parentJoint
            if index < self._self_pair_count or not moving:
                gdata.deactivateCollisionPair(index)
        return geometry, gdata

    def collisions(self, q_batch: np.ndarray) -> np.ndarray:
        """Collision status (N,) of a batch, in one Pinocchio call.

        A posture collides when any self pair touches (margin 0) or any
        robot-obstacle pair comes closer than the ``clearance``. Uses
        ``pin.computeCollisionsInParallel`` with a ``GeometryPool``, on
        :func:`~ftp.kernels.thread_count` threads for large batches.
        """
        q_batch = check_batch("Q", q_batch, self.n)
        if not self.collision_model.collisionPairs or len(q_batch) == 0:
            return np.zeros(len(q_batch), dtype=bool)
        threads = min(thread_count(), max(1, len(q_batch) // COLLISION_ROWS))
        if self._pool is None or self._pool.size() < threads:
            self._pool = pin.GeometryPool(self.model, self.collision_model, threads)
            for gdata in self._pool.getGeometryDatas():
                self._set_margins(gdata)
        q_cols = np.asfortranarray(q_batch.T)
        return np.asarray(
            pin.computeCollisionsInParallel(threads, self._pool, q_cols, True), dtype=bool
        )

    def collision_causes(self, q_batch: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """What each posture of a batch touches: itself, and which obstacles.

        Slower than :meth:`collisions` (every pair of every colliding posture
        is checked, one posture per Pinocchio call; the batch is first
        screened by :meth:`collisions`): meant for the postures a diagnosis
        re-examines.

        Returns:
            ``(self_hits (N,), obstacle_hits (len(obstacles), N))``: whether
            any self pair touches (margin 0), and per obstacle whether a link
            comes closer to it than the ``clearance``.
        """
        q_batch = check_batch("Q", q_batch, self.n)
        count = len(q_batch)
        self_hits = np.zeros(count, dtype=bool)
        obstacle_hits = np.zeros((len(self.obstacles), count), dtype=bool)
        pairs = self.collision_model.collisionPairs
        if not pairs:
            return self_hits, obstacle_hits
        owner = np.array(
            [
                self._obstacle_of.get(p.second, self._obstacle_of.get(p.first, -1))
                if i >= self._self_pair_count
                else -1
                for i, p in enumerate(pairs)
            ]
        )
        results = self.collision_data.collisionResults
        # a posture :meth:`collisions` (batched, stopping at its first contact) finds
        # free touches nothing: only the others are checked pair by pair
        for row in np.flatnonzero(self.collisions(q_batch)):
            q = q_batch[row]
            pin.computeCollisions(
                self.model, self.data, self.collision_model, self.collision_data, q, False
            )
            hit = np.fromiter((r.isCollision() for r in results), bool, len(pairs))
            self_hits[row] = hit[owner < 0].any()
            touched = np.unique(owner[hit & (owner >= 0)])
            obstacle_hits[touched, row] = True
        return self_hits, obstacle_hits

    # -- internals ------------------------------------------------------------

    def _add_obstacles(self) -> None:
        """Add the obstacles and one pair per robot geometry and obstacle.

        Against an obstacle that :attr:`~ftp.model.obstacles.Obstacle.pairs_with_vertices`
        (a half-space) a mesh is paired through the point set of its vertices
        (a ``coal.Convex``): whether, and by how much, a set of points lies
        beyond a plane depends on its extreme vertex only, so the answer is
        the mesh's, and coal finds it without walking the mesh's
        bounding-volume tree (about 25 times faster).
        """
        robot_ids = list(range(self._robot_geometry_count))
        vertex_ids: list[int] | None = None
        for index, obstacle in enumerate(self.obstacles):
            geometry, placement = obstacle.collision_geometry()
            obj = pin.GeometryObject(f"obstacle_{index}", 0, placement, geometry)
            gid = self.collision_model.addGeometryObject(obj)
            self._obstacle_of[gid] = index
            partners = robot_ids
            if obstacle.pairs_with_vertices:
                if vertex_ids is None:
                    vertex_ids = self._add_vertex_sets()
                partners = vertex_ids
            for rid in partners:
                self.collision_model.addCollisionPair(pin.CollisionPair(rid, gid))

    def _add_vertex_sets(self) -> list[int]:
        """Point-set twins of the robot's meshes (for half-space pairs).

        Returns:
            Per robot geometry, the index of its twin (itself when not a mesh).
        """
        ids = []
        for rid in range(self._robot_geometry_count):
            obj = self.collision_model.geometryObjects[rid]
            geometry = obj.geometry
            if not isinstance(geometry, coal.BVHModelBase) or geometry.num_vertices == 0:
                ids.append(rid)
                continue
            if geometry.convex is None:
                geometry.buildConvexRepresentation(False)
            twin = pin.GeometryObject(
                name=f"{obj.name}_vertices",
                parent_frame=int(obj.parentFrame),
                parent_joint=int(obj.parentJoint),
                collision_geometry=geometry.convex,
                placement=obj.placement,
            )
            tid = self.collision_model.addGeometryObject(twin)
            self._twin_of[tid] = rid
            ids.append(tid)
        return ids

    def _set_margins(self, gdata: pin.GeometryData) -> None:
        """Margin 0 on self pairs, ``clearance`` on robot-obstacle pairs."""
        for index, request in enumerate(gdata.collisionRequests):
            request.security_margin = self.clearance if index >= self._self_pair_count else 0.0

    def __repr__(self) -> str:
        return (
            f"CollisionWorld(geometries={self._robot_geometry_count}, "
            f"self_pairs={self._self_pair_count}, obstacles={len(self.obstacles)}, "
            f"clearance={self.clearance})"
        )
