"""Self-collision pairs of an arm: from an SRDF, or computed as a setup assistant would.

An arm checks link against link only for the *self pairs* of its collision
model. Which pairs those are is the robot's business, not the task's: links
that touch by design (at a joint) or can never touch must be left out, or
every posture collides or time is wasted. Two sources:

* an SRDF (:func:`srdf_disabled_links`): every pair of geometries on
  different links, minus the link pairs its ``disable_collisions`` entries
  name; the file is untrusted input, parsed as data by
  :mod:`xml.etree.ElementTree` (no DOCTYPE, no entities, size-capped by the
  caller);
* without one, the pairs MoveIt's setup assistant keeps
  (:func:`sampled_pairs`): every pair of geometries on different links, minus
  adjacent links (joined by a joint), minus pairs in collision at the neutral
  posture (the assistant's "default"), minus pairs in collision in at least
  :data:`ALWAYS_FRACTION` of :data:`SAMPLES` random postures within the
  limits ("always"), minus pairs in collision at none of them ("never").
  Seeded, so the same robot gets the same pairs; cached by the robot's
  content (:func:`cached_sampled_pairs`, :func:`cache_dir`).

Adjacent links are never kept, whatever the source: they touch at their joint.
A pair is a pair of geometry names of the collision model.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import tempfile
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pinocchio as pin

from ..exceptions import RobotError
from .collision import query_each_alone

__all__ = [
    "adjacent_links",
    "without_adjacent_links",
    "ALWAYS_FRACTION",
    "CACHE_ENV",
    "MAX_SRDF_BYTES",
    "SAMPLES",
    "SEED",
    "SelfPairs",
    "Srdf",
    "SrdfError",
    "apply_pairs",
    "cache_dir",
    "cached_sampled_pairs",
    "candidate_pairs",
    "model_description",
    "pair_indices",
    "sampled_pairs",
    "srdf_disabled_links",
    "srdf_pairs",
]

#: Random postures the computed pairs are judged on.
SAMPLES = 3000
#: Seed of those postures.
SEED = 20260101
#: A pair in collision in at least this share of the samples is "always" in
#: collision and left out (the setup assistant's default, 95 %).
ALWAYS_FRACTION = 0.95
#: Most collision geometries whose pairs are judged by sampling (beyond: give an SRDF).
MAX_SAMPLED_GEOMETRIES = 400
#: Longest the sampling may take [s] (beyond: give an SRDF).
MAX_SAMPLING_SECONDS = 60.0
#: Largest SRDF read [bytes].
MAX_SRDF_BYTES = 4 << 20
#: Largest cache file read [bytes].
MAX_CACHE_BYTES = 4 << 20
#: Environment variable naming the cache directory (overrides the default).
CACHE_ENV = "FTP_CACHE_DIR"
#: Version of the computation, part of the cache key (2: coal queried with
#: :func:`~ftp.model.collision.query_each_alone`'s requests).
_VERSION = 2
_LIMIT = np.pi  # range of a joint without finite limits [rad]
#: The size attributes of coal's primitive shapes (for :func:`model_description`).
_SHAPE_SIZES = ("radius", "halfLength", "halfSide", "radii", "n", "d")


class SrdfError(ValueError):
    """An SRDF that cannot be used (the caller names the file and field)."""


@dataclass(frozen=True)
class Srdf:
    """An SRDF read as data.

    Attributes:
        name: Its file, for messages and :attr:`SelfPairs.origin`.
        disabled: The link pairs its ``disable_collisions`` entries name.
    """

    name: str
    disabled: frozenset[frozenset[str]]


@dataclass(frozen=True)
class SelfPairs:
    """The self pairs of an arm and where they came from.

    Attributes:
        pairs: Geometry-name pairs.
        origin: For ``ftp info``: "from robot.srdf", "computed from 3000
            random postures (cached in ...)" and the like.
        elapsed_s: Time spent computing them (0 when read from the cache) [s].
    """

    pairs: tuple[tuple[str, str], ...]
    origin: str
    elapsed_s: float = 0.0


def _adjacent(model: pin.Model, a: int, b: int) -> bool:
    """Whether joints ``a`` and ``b`` are parent and child (their links are adjacent)."""
    return int(model.parents[a]) == b or int(model.parents[b]) == a


def adjacent_links(model: pin.Model, frame_a: int, frame_b: int) -> bool:
    """Whether two link (body) frames are joined by one joint, fixed or moving.

    A link's frame hangs on the frame of the joint that carries it, and that
    joint's frame on its parent link's frame: the links are adjacent when one
    is the other's parent that way (a locked joint of a reduced model is a
    fixed joint's frame, so the rule holds there too).
    """

    def parent_link(frame: int) -> int:
        return int(model.frames[int(model.frames[frame].parentFrame)].parentFrame)

    return frame_a != frame_b and (
        parent_link(frame_a) == frame_b or parent_link(frame_b) == frame_a
    )


def without_adjacent_links(model: pin.Model, collision: pin.GeometryModel) -> None:
    """Drop ``collision``'s pairs of geometries on adjacent links (:func:`adjacent_links`).

    Adjacent links touch at their joint in every posture: such a pair would
    make every posture a self-collision (the Kinova Jaco2's package SRDF does
    not disable them).
    """
    objects = collision.geometryObjects
    kept = [
        (int(p.first), int(p.second))
        for p in collision.collisionPairs
        if not adjacent_links(
            model, int(objects[p.first].parentFrame), int(objects[p.second].parentFrame)
        )
    ]
    apply_pairs(collision, kept)


def candidate_pairs(model: pin.Model, collision: pin.GeometryModel) -> list[tuple[int, int]]:
    """Index pairs of geometries on different, non-adjacent links (joints)."""
    objects = collision.geometryObjects
    out = []
    for i in range(len(objects)):
        for j in range(i + 1, len(objects)):
            a, b = int(objects[i].parentJoint), int(objects[j].parentJoint)
            if a != b and not _adjacent(model, a, b):
                out.append((i, j))
    return out


def apply_pairs(collision: pin.GeometryModel, pairs: Iterable[tuple[int, int]]) -> None:
    """Make ``pairs`` (geometry indices) the collision pairs of ``collision``."""
    collision.removeAllCollisionPairs()
    for i, j in pairs:
        collision.addCollisionPair(pin.CollisionPair(i, j))


def _names(
    collision: pin.GeometryModel, pairs: Sequence[tuple[int, int]]
) -> tuple[tuple[str, str], ...]:
    objects = collision.geometryObjects
    return tuple((objects[i].name, objects[j].name) for i, j in pairs)


# -- SRDF ---------------------------------------------------------------------


def srdf_disabled_links(text: str) -> set[frozenset[str]]:
    """The link pairs an SRDF's ``disable_collisions`` entries name.

    Raises:
        SrdfError: If the text is not XML, has a DOCTYPE (entities), is not a
            ``<robot>`` or an entry lacks ``link1``/``link2``.
    """
    if "<!DOCTYPE" in text or "<!ENTITY" in text:
        raise SrdfError("a DOCTYPE or entity declaration is not allowed in an SRDF")
    try:
        root = ElementTree.fromstring(text)
    except ElementTree.ParseError as exc:
        raise SrdfError(f"not valid XML: {exc}") from None
    if root.tag != "robot":
        raise SrdfError(f"the root element is <{root.tag}>, not <robot>")
    disabled = set()
    for entry in root.iter("disable_collisions"):
        first, second = entry.get("link1"), entry.get("link2")
        if not first or not second:
            raise SrdfError("a <disable_collisions> entry lacks link1 or link2")
        disabled.add(frozenset((first, second)))
    return disabled


def srdf_pairs(model: pin.Model, collision: pin.GeometryModel, srdf: Srdf) -> SelfPairs:
    """Pairs of geometries on different, non-adjacent links minus the SRDF's disabled links.

    A geometry's link is the body frame it hangs on. Link names the model
    does not have are ignored (an SRDF often names a gripper's links too).

    Args:
        model: The kinematic model.
        collision: Its collision geometry.
        srdf: The SRDF.
    """
    objects = collision.geometryObjects
    links = [model.frames[int(o.parentFrame)].name for o in objects]
    kept = [
        (i, j)
        for i, j in candidate_pairs(model, collision)
        if frozenset((links[i], links[j])) not in srdf.disabled
    ]
    return SelfPairs(_names(collision, kept), f"from {srdf.name}")


# -- sampling -----------------------------------------------------------------


def _sample_box(model: pin.Model) -> tuple[np.ndarray, np.ndarray]:
    """Joint ranges sampled [rad]: the model's limits, [-pi, pi] where they are not finite."""
    lower = np.array(model.lowerPositionLimit, dtype=float)
    upper = np.array(model.upperPositionLimit, dtype=float)
    bad = ~(np.isfinite(lower) & np.isfinite(upper) & (upper > lower) & (upper - lower < 1e3))
    lower[bad], upper[bad] = -_LIMIT, _LIMIT
    return lower, upper


def sampled_pairs(
    model: pin.Model,
    collision: pin.GeometryModel,
    samples: int = SAMPLES,
    seed: int = SEED,
) -> list[tuple[int, int]]:
    """The pairs a setup assistant keeps, judged on ``samples`` random postures.

    Candidates are :func:`candidate_pairs`; dropped are those in collision at
    the neutral posture (clipped into the limits), in collision in at least
    :data:`ALWAYS_FRACTION` of the samples, or in none of them. One
    ``pin.computeCollisions`` per posture over the pairs still undecided: a
    pair that has collided once and been free in more than
    ``1 - ALWAYS_FRACTION`` of all samples is kept and no longer checked.

    Returns:
        The kept geometry index pairs.
    """
    geometries = len(collision.geometryObjects)
    if geometries > MAX_SAMPLED_GEOMETRIES:
        raise RobotError(
            f"{geometries} collision geometries: self pairs are computed by sampling for at most "
            f"{MAX_SAMPLED_GEOMETRIES}; give the arm's SRDF ([robot] srdf)"
        )
    deadline = time.monotonic() + MAX_SAMPLING_SECONDS
    cands = candidate_pairs(model, collision)
    if not cands:
        return []
    geometry = collision.copy()
    apply_pairs(geometry, cands)
    gdata = geometry.createData()
    query_each_alone(gdata)
    data = model.createData()
    lower, upper = _sample_box(model)
    neutral = np.clip(pin.neutral(model), lower, upper)
    pin.computeCollisions(model, data, geometry, gdata, neutral, False)
    results = gdata.collisionResults
    at_default = np.array([results[i].isCollision() for i in range(len(cands))])
    hits = np.zeros(len(cands), dtype=int)
    active = np.flatnonzero(~at_default)
    for i in np.flatnonzero(at_default):
        gdata.activeCollisionPairs[int(i)] = False
    free_needed = (1.0 - ALWAYS_FRACTION) * samples
    rng = np.random.default_rng(seed)
    postures = rng.uniform(lower, upper, size=(samples, model.nq))
    for count, q in enumerate(postures, start=1):
        if not active.size:
            break
        if time.monotonic() > deadline:
            raise RobotError(
                f"computing self pairs took more than {MAX_SAMPLING_SECONDS:g} s "
                f"({len(cands)} candidate pairs); give the arm's SRDF ([robot] srdf)"
            )
        pin.computeCollisions(model, data, geometry, gdata, q, False)
        hit = np.fromiter((results[int(i)].isCollision() for i in active), bool, active.size)
        hits[active] += hit
        decided = (hits[active] > 0) & (count - hits[active] > free_needed)
        if decided.any():
            for i in active[decided]:
                gdata.activeCollisionPairs[int(i)] = False
            active = active[~decided]
    # a pair still active was checked at every sample
    always = np.zeros(len(cands), dtype=bool)
    always[active] = hits[active] >= ALWAYS_FRACTION * samples
    keep = ~at_default & (hits > 0) & ~always
    return [cands[i] for i in np.flatnonzero(keep)]


# -- cache --------------------------------------------------------------------


def cache_dir() -> Path:
    """Where computed pairs are cached: ``$FTP_CACHE_DIR``, else ``$XDG_CACHE_HOME/ftp/self_pairs``.

    ``$XDG_CACHE_HOME`` defaults to ``~/.cache``.
    """
    override = os.environ.get(CACHE_ENV)
    if override:
        return Path(override)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "ftp" / "self_pairs"


def _robot_key(
    model: pin.Model, collision: pin.GeometryModel, urdf_text: str, samples: int, seed: int
) -> str:
    """SHA-256 of what the pairs depend on: the URDF, its mesh files' bytes, the sampling."""
    digest = hashlib.sha256()
    digest.update(f"ftp-self-pairs {_VERSION} {samples} {seed} {ALWAYS_FRACTION}\n".encode())
    digest.update(urdf_text.encode())
    for obj in collision.geometryObjects:
        path = str(getattr(obj, "meshPath", "") or "")
        digest.update(f"\n{obj.name} {path} ".encode())
        if path and os.path.isfile(path):
            with contextlib.suppress(OSError), open(path, "rb") as fh:
                for block in iter(lambda: fh.read(1 << 20), b""):
                    digest.update(block)
    return digest.hexdigest()


def model_description(model: pin.Model, collision: pin.GeometryModel) -> str:
    """A text that fixes what the computed pairs depend on, for a model without URDF text.

    One line per joint (name, type, parent, placement, limits) and per
    geometry (name, parent joint, placement, mesh file and scale), numbers at
    full precision: the cache key of an example-robot-data arm built by its
    package's loader (:func:`cached_sampled_pairs` hashes the mesh files'
    bytes as well).
    """

    def numbers(values: Iterable[float]) -> str:
        return " ".join(repr(float(v)) for v in values)

    def placement(se3: pin.SE3) -> str:
        return numbers(np.concatenate([np.ravel(se3.rotation), se3.translation]))

    lines = []
    for j in range(1, model.njoints):
        joint = model.joints[j]
        q = slice(joint.idx_q, joint.idx_q + joint.nq)
        lines.append(
            f"joint {model.names[j]} {joint.shortname()} {int(model.parents[j])} "
            f"{placement(model.jointPlacements[j])} "
            f"{numbers(model.lowerPositionLimit[q])} {numbers(model.upperPositionLimit[q])}"
        )
    for obj in collision.geometryObjects:
        shape = obj.geometry
        sizes = [np.ravel(getattr(shape, a)) for a in _SHAPE_SIZES if hasattr(shape, a)]
        lines.append(
            f"geometry {obj.name} {int(obj.parentJoint)} {placement(obj.placement)} "
            f"{getattr(obj, 'meshPath', '')} {numbers(getattr(obj, 'meshScale', ()))} "
            f"{type(shape).__name__} {numbers(np.concatenate(sizes) if sizes else ())}"
        )
    return "\n".join(lines)


def _read_cache(
    path: Path, collision: pin.GeometryModel, allowed: set[tuple[int, int]]
) -> list[tuple[int, int]] | None:
    """Pairs from a cache file, or ``None`` when it is absent or not a valid cache (untrusted)."""
    try:
        with path.open("rb") as fh:
            raw = fh.read(MAX_CACHE_BYTES + 1)
        if len(raw) > MAX_CACHE_BYTES:
            return None
        doc = json.loads(raw.decode())
    except (OSError, UnicodeDecodeError, ValueError, RecursionError):
        return None
    if not isinstance(doc, dict) or doc.get("version") != _VERSION:
        return None
    items = doc.get("pairs")
    if not isinstance(items, list):
        return None
    index = {o.name: i for i, o in enumerate(collision.geometryObjects)}
    out = []
    for item in items:
        if not (
            isinstance(item, list) and len(item) == 2 and all(isinstance(s, str) for s in item)
        ):
            return None
        if item[0] not in index or item[1] not in index:
            return None
        pair = tuple(sorted((index[item[0]], index[item[1]])))
        if pair not in allowed:
            return None
        out.append((pair[0], pair[1]))
    return out


def _write_cache(path: Path, names: tuple[tuple[str, str], ...], samples: int) -> bool:
    """Write the cache file atomically; ``False`` when the directory cannot be written."""
    doc = {"version": _VERSION, "samples": samples, "pairs": [list(p) for p in names]}
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".json", dir=path.parent)
        try:
            with os.fdopen(fd, "w") as fh:
                json.dump(doc, fh)
            os.replace(tmp, path)
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            raise
    except OSError:
        return False
    return True


def cached_sampled_pairs(
    model: pin.Model,
    collision: pin.GeometryModel,
    urdf_text: str,
    samples: int = SAMPLES,
    seed: int = SEED,
) -> SelfPairs:
    """:func:`sampled_pairs`, computed once per robot and cached in :func:`cache_dir`.

    The cache file is ``<sha256>.json``, the hash of the URDF text, the bytes
    of its mesh files and the sampling; it is written atomically, and a file
    that is not a valid cache for this robot is taken as absent (and
    rewritten). A cache directory that cannot be written is no error: the
    pairs are then computed each time.
    """
    path = cache_dir() / f"{_robot_key(model, collision, urdf_text, samples, seed)}.json"
    allowed = set(candidate_pairs(model, collision))
    cached = _read_cache(path, collision, allowed)
    if cached is not None:
        return SelfPairs(
            _names(collision, cached), f"computed from {samples} random postures (cached in {path})"
        )
    clock = time.perf_counter()
    kept = sampled_pairs(model, collision, samples, seed)
    elapsed = time.perf_counter() - clock
    names = _names(collision, kept)
    where = f"cached in {path}" if _write_cache(path, names, samples) else "not cached"
    origin = f"computed from {samples} random postures in {elapsed:.2f} s ({where})"
    return SelfPairs(names, origin, elapsed)


def pair_indices(collision: pin.GeometryModel, pairs: SelfPairs) -> list[tuple[int, int]]:
    """Geometry index pairs of ``pairs`` (names of ``collision``'s geometries)."""
    index = {o.name: i for i, o in enumerate(collision.geometryObjects)}
    return [(index[a], index[b]) for a, b in pairs.pairs]
