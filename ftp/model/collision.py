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

import threading
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import coal
import numpy as np
import pinocchio as pin

from ..angles import wrap
from ..exceptions import FtpError
from ..kernels import thread_count
from .kinematics import check_batch
from .obstacles import Obstacle
from .reach import reach_bounds, supporting_joints

__all__ = [
    "CollisionWorld",
    "FixedContact",
    "MAX_OBSTACLES",
    "SCREEN_ABSOLUTE_M",
    "SCREEN_QUANTILES",
    "SCREEN_RELATIVE",
    "SCREEN_STRIDE",
    "Screened",
    "query_each_alone",
]

#: Most obstacles a collision world takes (their loading is cubic, see above).
MAX_OBSTACLES = 1000


#: Postures per thread below which a batch's collisions stay on one thread
#: (a posture costs microseconds in coal: far more than a kernel row).
COLLISION_ROWS = 64

#: Rows from one anchor of :meth:`CollisionWorld.screen` to the next.
SCREEN_STRIDE = 32

#: The screen's allowance for coal's tolerance: a pair counts as far when its
#: bound exceeds its margin by ``SCREEN_ABSOLUTE_M + SCREEN_RELATIVE * d`` [m]
#: (ten times GJK's relative tolerance of 1e-6, see :meth:`CollisionWorld.screen`).
SCREEN_ABSOLUTE_M = 1e-5
#: See :data:`SCREEN_ABSOLUTE_M`.
SCREEN_RELATIVE = 1e-5
#: Quantiles of the blocks' spreads that make the classes of a level of
#: :meth:`CollisionWorld.screen` (one margin budget each).
SCREEN_QUANTILES = (0.5, 0.9, 1.0)


def _halvings(stride: int) -> list[int]:
    """The screen's block sizes: ``stride``, half of it, ... down to 1.

    Halving rather than quartering: on ``panda_pose``'s certification the
    levels 32, 8, 1 checked 68,320 anchors, 32, 16, 8, 4, 2, 1 checked
    50,745 (``bench/sweep_work.py``); the screen is coal's answer whatever
    its levels (``tests/test_collision_screen.py``).
    """
    levels = [stride]
    while levels[-1] > 1:
        levels.append(levels[-1] // 2)
    return levels


def query_each_alone(gdata: pin.GeometryData) -> None:
    """Set every request of ``gdata`` to answer each query on its own, contacts included.

    Pinocchio's requests (4.1 with coal 3) warm-start GJK from the pair's
    previous query (``enable_cached_gjk_guess``) and ask for no contact
    (``enable_contact`` false). Measured on the 342,572 preimage samples of
    ``tasks/planar3r_paredis.toml`` (cylinder links in the plane of a
    cylinder obstacle's mid-section): with those settings coal called 12
    samples free whose links penetrate the obstacle, by up to 0.21 m (a
    link's axis through the obstacle's axis, ``pin.computeDistance``
    -0.21 m; one such posture is free even queried first, on fresh data), and
    4 answers hung on the order of the batch. With coal's own defaults (no
    cached guess, contact on) each one is found, in either order
    (``tests/test_collision_screen.py``). A colliding pair then costs coal's
    penetration step as well: that batch, 30 % of it in collision, 0.67 ->
    1.45 s; a free posture costs the same.
    """
    with warnings.catch_warnings():
        # coal 3 calls the flag deprecated, yet it overrides gjk_initial_guess
        warnings.simplefilter("ignore", DeprecationWarning)
        for request in gdata.collisionRequests:
            request.enable_cached_gjk_guess = False
            request.gjk_initial_guess = coal.GJKInitialGuess.DefaultGuess
            request.enable_contact = True
        for request in gdata.distanceRequests:
            request.enable_cached_gjk_guess = False
            request.gjk_initial_guess = coal.GJKInitialGuess.DefaultGuess


def _spans_space(mesh: coal.BVHModelBase) -> bool:
    """Whether a mesh's vertices span 3-D space (its convex hull has a volume).

    The smallest singular value of the centred vertices against 1e-9 of the largest.
    """
    if mesh.num_vertices < 4:
        return False
    vertices = np.asarray(mesh.vertices(), dtype=float)
    spread = np.linalg.svd(vertices - vertices.mean(axis=0), compute_uv=False)
    return bool(spread[-1] > 1e-9 * max(spread[0], 1e-300))


class Screened(NamedTuple):
    """What :meth:`CollisionWorld.screen` found for a batch of N postures.

    Attributes:
        collision: Collision status (N,), exactly :meth:`CollisionWorld.collisions`'s.
        anchors: Postures whose distances were measured (the anchors).
        to_coal: Postures the bound could not prove free, checked by coal.
    """

    collision: np.ndarray
    anchors: int
    to_coal: int


class _Screen(NamedTuple):
    """The hull world of :meth:`CollisionWorld.screen` and the bound of each of its pairs.

    Attributes:
        geometry: The collision model with each mesh as its convex hull.
        pairs: Indices (P,) of the pairs whose distance a joint can change.
        weights: Bound (P, n) of their change of distance per radian of each
            joint [m/rad].
        margins: Their own margins (P,) [m]: the ``clearance`` or 0.
        constant: Indices of the pairs no joint moves (deactivated in the pool).
        blocked: Whether one of those is within its margin (then every
            posture may collide, and nothing is screened).
        pool: The anchors' geometry data, one per thread (built on first use).
    """

    geometry: pin.GeometryModel
    pairs: np.ndarray
    weights: np.ndarray
    margins: np.ndarray
    constant: np.ndarray
    blocked: bool
    pool: pin.GeometryPool | None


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
        self._screen: _Screen | None = None
        self._screen_built = False
        self._screen_lock = threading.Lock()
        self._reach: np.ndarray | None = None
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
        geometry = self._hull_geometry()
        gdata = geometry.createData()
        query_each_alone(gdata)
        objects = source.geometryObjects
        for index, pair in enumerate(source.collisionPairs):
            moving = objects[pair.first].parentJoint or objects[pair.second].parentJoint
            if index < self._self_pair_count or not moving:
                gdata.deactivateCollisionPair(index)
        return geometry, gdata

    def _hull_geometry(self) -> pin.GeometryModel:
        """The collision model with each mesh replaced by its convex hull, all pairs kept.

        A mesh whose vertices do not span 3-D space (a flat plate, a line) is
        kept as it is: coal's hull (qhull) crashes the process on it (coal
        3.0.3), and the mesh is exact where its hull would be a lower bound.
        """
        geometry = pin.GeometryModel()
        for obj in self.collision_model.geometryObjects:
            shape = obj.geometry
            if isinstance(shape, coal.BVHModelBase) and _spans_space(shape):
                shape.buildConvexHull(False, "Qt")  # the mesh itself is left as it is
                shape = shape.convex
            geometry.addGeometryObject(
                pin.GeometryObject(obj.name, obj.parentJoint, obj.parentFrame, obj.placement, shape)
            )
        for pair in self.collision_model.collisionPairs:
            geometry.addCollisionPair(pair)
        return geometry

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

    def collisions_along(self, q_batch: np.ndarray) -> np.ndarray:
        """Collision status (N,) of a batch whose consecutive rows are near each other.

        Exactly :meth:`collisions`'s answer, sooner for such batches (an
        executor's runs, flattened run by run): see :meth:`screen`.
        """
        return self.screen(q_batch).collision

    def screen(
        self, q_batch: np.ndarray, stride: int = SCREEN_STRIDE, reach_scale: float = 1.0
    ) -> Screened:
        """Collision status of a batch; coal's own check only for the rows a bound cannot clear.

        The rows are cut into blocks of ``stride`` consecutive rows; each
        block's middle row is its *anchor* :math:`q_a`, and :math:`s_k`
        bounds how far joint :math:`k` is from it over the block,
        :math:`|\\operatorname{wrap}(q_k - q_{a,k})| \\le s_k`. Between
        :math:`q_a` and a posture :math:`q`, a point of geometry :math:`g`
        moves by at most :math:`\\sum_k \\rho_{g,k}
        |\\operatorname{wrap}(q_k - q_{a,k})|`
        (:func:`~ftp.model.reach.reach_bounds`). A pair's distance is
        1-Lipschitz in the displacement of its points, and unchanged by the
        joints that move both of its geometries (they move them as one rigid
        body), so over the block

        .. math::

            d_p(q) \\ge d_p(q_a) - \\sum_k w_{p,k}\\, s_k, \\qquad
            w_{p,k} = \\rho_{g,k}\\,[k \\text{ moves } g \\text{ only}]
            + \\rho_{h,k}\\,[k \\text{ moves } h \\text{ only}]

        for a pair of geometries :math:`(g, h)` (an obstacle has no joints:
        :math:`w_p = \\rho_g`). One coal collision check at the anchor, the
        meshes as their convex hulls (which enclose them: the hulls' distance
        is a lower bound of the meshes') and each pair's margin raised from
        :math:`m_p` (the ``clearance``, 0 for a self pair) to

        .. math::

            M_p = m_p + \\sum_k w_{p,k}\\, s_k + \\epsilon, \\qquad
            \\epsilon = 10^{-5}\\,\\mathrm{m} + 10^{-5} M_p,

        that finds no contact proves :math:`d_p(q_a) > M_p` for every pair,
        hence :math:`d_p(q) > m_p + \\epsilon` at every row of the block: all
        are free. Coal's GJK stops within a relative tolerance of
        :math:`10^{-6}` (``gjk_tolerance``, the same in its collision and
        distance requests), ten times inside :math:`\\epsilon`, so a row the
        screen calls free is one coal's own check calls free too (a true
        distance beyond the margin by :math:`\\epsilon` is not one GJK can
        mistake for a contact).

        The blocks of a level fall into classes by their spreads (the
        :data:`SCREEN_QUANTILES` of the spreads left, joint by joint; one
        margin budget :math:`s` per class, one batched coal call each). The
        rows of the blocks not cleared go to the next level, with blocks of
        half as many rows, and so on down to one row (its own anchor: :math:`s = 0`,
        only the hulls' check). The rows left after it go to
        :meth:`collisions`: each colliding row is coal's answer. The pairs no
        joint moves (a link fixed to the world, against an obstacle or a
        link fixed too; two geometries of one link) are measured once: if one
        is within its margin, nothing is screened (coal answers every row).

        Args:
            q_batch: Postures (N, n) [rad].
            stride: Rows in a block of the first level (at least 1).
            reach_scale: Factor on the bounds; 1 (the default) keeps them
                true bounds. Below 1 the answer may be wrong: for the tests
                that show the screen can fail.

        Returns:
            The collision status, the anchors checked and the rows left to coal.
        """
        q_batch = check_batch("Q", q_batch, self.n)
        count = len(q_batch)
        if not self.collision_model.collisionPairs or count == 0:
            return Screened(np.zeros(count, dtype=bool), 0, 0)
        if not self._screen_built:
            self._screen, self._screen_built = self._screen_world(), True
        world = self._screen
        if world is None or world.blocked:
            return Screened(self.collisions(q_batch), 0, count)
        finite = np.isfinite(q_batch).all(axis=1)
        left = np.flatnonzero(finite)  # (a row with a NaN goes to coal: no bound holds there)
        anchors = 0
        stride = max(int(stride), 1)
        for level_stride in _halvings(stride):
            if len(left) == 0:
                break
            left, checked = self._clear_blocks(q_batch, left, level_stride, reach_scale)
            anchors += checked
        left = np.union1d(left, np.flatnonzero(~finite))
        collision = np.zeros(count, dtype=bool)
        if len(left):
            collision[left] = self.collisions(q_batch[left])
        return Screened(collision, anchors, len(left))

    def _clear_blocks(
        self, q_batch: np.ndarray, rows: np.ndarray, stride: int, scale: float
    ) -> tuple[np.ndarray, int]:
        """One level of :meth:`screen`: the rows of ``rows`` it leaves, and its anchors."""
        world = self._screen
        assert world is not None
        count = len(rows)
        blocks = -(-count // stride)
        padded = np.append(rows, np.full(blocks * stride - count, rows[-1])).reshape(blocks, stride)
        sizes = np.minimum(stride, count - stride * np.arange(blocks))
        anchor = padded[np.arange(blocks), sizes // 2]
        spread = np.abs(wrap(q_batch[padded] - q_batch[anchor][:, None, :])).max(axis=1)
        cleared = np.zeros(blocks, dtype=bool)
        unclassed = np.ones(blocks, dtype=bool)
        checked = 0
        for quantile in SCREEN_QUANTILES:
            reach = np.quantile(spread[unclassed], quantile, axis=0)  # s_k (n,)
            members = np.flatnonzero(unclassed & np.all(spread <= reach, axis=1))
            if len(members) == 0:
                continue
            unclassed[members] = False
            raised = world.margins + scale * world.weights @ reach
            raised += SCREEN_ABSOLUTE_M + SCREEN_RELATIVE * raised
            hit = self._anchor_contacts(q_batch[anchor[members]], raised)
            cleared[members[~hit]] = True
            checked += len(members)
            if not unclassed.any():
                break
        keep = ~np.repeat(cleared, stride)[:count]
        return rows[keep], checked

    def _anchor_contacts(self, q_anchors: np.ndarray, margins: np.ndarray) -> np.ndarray:
        """Whether each anchor (A,) has a pair of the hull world within its raised margin.

        The margins are set on the pool's requests and read by coal under one
        lock: two threads screening with one world never mix their margins.
        """
        threads = min(thread_count(), max(1, len(q_anchors) // COLLISION_ROWS))
        with self._screen_lock:
            world = self._screen
            assert world is not None
            if world.pool is None or world.pool.size() < threads:
                pool = pin.GeometryPool(self.model, world.geometry, threads)
                for gdata in pool.getGeometryDatas():
                    query_each_alone(gdata)
                    for index in world.constant:
                        gdata.deactivateCollisionPair(int(index))
                world = self._screen = world._replace(pool=pool)
            assert world.pool is not None
            for gdata in world.pool.getGeometryDatas():
                requests = gdata.collisionRequests
                for index, margin in zip(world.pairs.tolist(), margins.tolist()):
                    requests[index].security_margin = margin
            q_cols = np.asfortranarray(q_anchors.T)
            return np.asarray(
                pin.computeCollisionsInParallel(threads, world.pool, q_cols, True), dtype=bool
            )

    @property
    def reach(self) -> np.ndarray | None:
        """The reach bounds :math:`\\rho_{g,k}` (G, n) of every geometry and joint [m].

        See :func:`~ftp.model.reach.reach_bounds` (rows in the order of
        ``collision_model.geometryObjects``; ``None`` when a joint is not
        revolute).
        """
        if self._reach is None:
            self._reach = reach_bounds(self.model, self.collision_model)
        return self._reach

    @property
    def pair_reach(self) -> np.ndarray | None:
        """Bound :math:`w_{p,k}` (pairs, n) of each pair's change of distance per radian [m/rad].

        For the pair of geometries :math:`(g, h)`, :math:`|d_p(q') - d_p(q)|
        \\le \\sum_k w_{p,k} |\\operatorname{wrap}(q'_k - q_k)|` with
        :math:`w_{p,k} = \\rho_{g,k}` when joint :math:`k` moves :math:`g` but
        not :math:`h`, :math:`\\rho_{h,k}` when it moves :math:`h` but not
        :math:`g`, and 0 otherwise (a joint that moves both moves them as one
        rigid body; an obstacle moves with no joint). Rows in the order of
        ``collision_model.collisionPairs``; ``None`` when a joint is not revolute.
        """
        rho = self.reach
        if rho is None:
            return None
        moves = np.zeros(rho.shape, dtype=bool)
        for index, obj in enumerate(self.collision_model.geometryObjects):
            for joint in supporting_joints(self.model, int(obj.parentJoint)):
                moves[index, self.model.idx_qs[joint]] = True
        weights = np.zeros((len(self.collision_model.collisionPairs), self.n))
        for index, pair in enumerate(self.collision_model.collisionPairs):
            first, second = int(pair.first), int(pair.second)
            weights[index] = rho[first] * (moves[first] & ~moves[second])
            weights[index] += rho[second] * (moves[second] & ~moves[first])
        return weights

    def _screen_world(self) -> _Screen | None:
        """The screen's hull world and pair bounds (``None`` without a bound: a prism)."""
        weights = self.pair_reach
        if weights is None:
            return None
        geometry = self._hull_geometry()
        gdata = geometry.createData()
        query_each_alone(gdata)
        margins = np.where(np.arange(len(weights)) >= self._self_pair_count, self.clearance, 0.0)
        # a pair whose bound is zero is one no joint changes: measured once
        constant = np.flatnonzero(~(weights > 0).any(axis=1))
        moving = np.flatnonzero((weights > 0).any(axis=1))
        blocked = False
        if len(constant):
            pin.updateGeometryPlacements(
                self.model, self.data, geometry, gdata, pin.neutral(self.model)
            )
            for index in constant.tolist():
                distance = pin.computeDistance(geometry, gdata, index).min_distance
                allowance = SCREEN_ABSOLUTE_M + SCREEN_RELATIVE * abs(distance)
                blocked = blocked or distance - margins[index] - allowance <= 0
        return _Screen(geometry, moving, weights[moving], margins[moving], constant, blocked, None)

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
        """Margin 0 on self pairs, ``clearance`` on robot-obstacle pairs; each query alone."""
        query_each_alone(gdata)
        for index, request in enumerate(gdata.collisionRequests):
            request.security_margin = self.clearance if index >= self._self_pair_count else 0.0

    def __repr__(self) -> str:
        return (
            f"CollisionWorld(geometries={self._robot_geometry_count}, "
            f"self_pairs={self._self_pair_count}, obstacles={len(self.obstacles)}, "
            f"clearance={self.clearance})"
        )
