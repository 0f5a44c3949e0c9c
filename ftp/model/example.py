"""Arms from example-robot-data, by name.

The package's loader runs once per name (cached); each arm is reduced to the
chain from the root to its tip (other joints locked at the loader's
reference posture) and gets the self pairs of the package's SRDF, or of one
the task gives; an arm the package ships without an SRDF (the UR10, the
limited UR3) gets the pairs a URDF arm gets: computed over random postures
with the SRDF adjacency rule, once per robot and cached
(:func:`~ftp.model.self_collision.cached_sampled_pairs`).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from os.path import join
from pathlib import Path
from typing import Any, NamedTuple, TypeVar

import numpy as np
import pinocchio as pin

from ..exceptions import FrameNotFound, RobotError
from .arm import Arm
from .continuous import angles_from_configuration, revolute_model
from .native import captured_stderr
from .self_collision import (
    Srdf,
    apply_pairs,
    cached_sampled_pairs,
    model_description,
    pair_indices,
    srdf_pairs,
    without_adjacent_links,
)

__all__ = ["RecipeUrdf", "example_arm", "example_robot_names", "load_example", "recipe_urdf"]


class _OffChain(NamedTuple):
    """The joints off the chain to a tip, and the posture they are locked at."""

    joints: list[int]
    posture: np.ndarray

    def reduced(self, model: pin.Model, geometry: pin.GeometryModel) -> pin.GeometryModel:
        """``geometry`` (of ``model``) on the reduced model: ``pin.buildReducedModel``'s."""
        if not self.joints:
            return geometry
        return pin.buildReducedModel(model, geometry, self.joints, self.posture)[1]


def _lock_joints_off_chain(
    model: pin.Model,
    collision: pin.GeometryModel,
    tip: str,
    q_lock: np.ndarray | None = None,
) -> tuple[pin.Model, pin.GeometryModel, _OffChain]:
    """Reduce a model to the chain of joints from the root to ``tip``.

    Joints off that chain (gripper fingers, other branches) are locked with
    ``pin.buildReducedModel`` at ``q_lock`` (the neutral posture when
    ``None``). Frames, and the geometry of the locked links, are kept; the
    returned :class:`_OffChain` reduces another geometry model (the visual
    one) the same way.
    """
    frame = model.frames[model.getFrameId(tip)]
    chain = set()
    joint = int(frame.parentJoint)
    while joint > 0:
        chain.add(joint)
        joint = int(model.parents[joint])
    locked = [j for j in range(1, model.njoints) if j not in chain]
    q0 = pin.neutral(model) if q_lock is None else np.asarray(q_lock, dtype=float)
    off_chain = _OffChain(locked, q0)
    if not locked:
        return model, collision, off_chain
    reduced, geom = pin.buildReducedModel(model, collision, locked, q0)
    return reduced, geom, off_chain


def _set_self_collision_pairs(
    model: pin.Model,
    collision: pin.GeometryModel,
    srdf_path: str | None,
    srdf: Srdf | None = None,
    name: str = "",
) -> str:
    """Replace the pairs of ``collision`` by an example-robot-data arm's self pairs.

    With ``srdf`` (the task's own), :func:`~ftp.model.self_collision.srdf_pairs`.
    Else every pair of geometries on different joints
    (``GeometryModel.addAllCollisionPairs``), minus the pairs the package's
    SRDF (``srdf_path``, a trusted file of the installed package) disables
    (pairs that never touch) and the pairs of adjacent links
    (:func:`~ftp.model.self_collision.without_adjacent_links`), which touch at
    their joint in every posture. Without one, the pairs are
    computed as a URDF arm's are
    (:func:`~ftp.model.self_collision.cached_sampled_pairs`), keyed by the
    reduced model's own description
    (:func:`~ftp.model.self_collision.model_description`) since the arm has no
    URDF text of its own.

    Returns:
        Where the pairs came from (:attr:`~ftp.model.collision.CollisionWorld.self_pairs_origin`).
    """
    if srdf is not None:
        pairs = srdf_pairs(model, collision, srdf)
        apply_pairs(collision, pair_indices(collision, pairs))
        return pairs.origin
    collision.removeAllCollisionPairs()
    if srdf_path is None:
        key = f"example-robot-data {name}\n{model_description(model, collision)}"
        computed = cached_sampled_pairs(model, collision, key)
        apply_pairs(collision, pair_indices(collision, computed))
        return f"{computed.origin}; example-robot-data has no SRDF for it"
    collision.addAllCollisionPairs()
    pin.removeCollisionPairs(model, collision, srdf_path, False)
    without_adjacent_links(model, collision)  # an SRDF that leaves them would forbid every posture
    return f"from example-robot-data's SRDF ({srdf_path})"


@dataclass(frozen=True)
class _ExampleRobot:
    """What one example-robot-data loader delivers (cached, copied on use).

    ``visual`` builds the visual geometry of ``model`` (once; cached): the
    visual meshes (COLLADA files on most arms) take most of a loader's time
    (0.64 s of 0.68 s on the Panda, ``bench/sweep_work.py``) and only a viewer
    needs them.
    """

    model: pin.Model
    collision: pin.GeometryModel
    visual: Callable[[], pin.GeometryModel]
    srdf_path: str | None
    reference: np.ndarray


_Loaded = TypeVar("_Loaded")


def _loaded(call: Callable[[], _Loaded], name: str) -> _Loaded:
    """``call()``, the loaders' assorted exceptions and native output as one :class:`RobotError`."""
    with captured_stderr() as native:
        try:
            result = call()
        except Exception as exc:  # the loaders raise assorted types (OSError, ValueError)
            error: Exception | None = exc
        else:
            error = None
    if error is not None:
        detail = " ".join((str(error) + " " + native.text).split())
        raise RobotError(f"cannot load example-robot-data model {name!r}: {detail}") from None
    return result


@functools.lru_cache(maxsize=8)
def load_example(name: str) -> _ExampleRobot:
    """Run the example-robot-data loader ``name`` once, its visual meshes when first asked for.

    A loader class that keeps the package's own recipe
    (``RobotLoader.__init__``, a URDF) is followed step by step here with
    the collision geometry only: its model, collision geometry, SRDF
    parameters and reference posture are the loader's
    (``tests/test_example_robots.py`` compares them with the loader's own
    result), and its visual geometry is parsed from the same URDF and
    package directory on first use. A loader with its own ``__init__`` runs
    as it is.
    """
    from example_robot_data import robots_loader

    cls = robots_loader.ROBOTS.get(name)
    recipe = None if cls is None else _loaded(lambda: recipe_urdf(cls), name)
    if recipe is None:
        inst = _loaded(lambda: robots_loader.loader(name), name)
        wrapper = inst.robot
        visual = wrapper.visual_model
        return _ExampleRobot(
            wrapper.model,
            wrapper.collision_model,
            lambda: visual,
            _srdf_path(inst, inst.model_path),
            np.array(wrapper.q0, dtype=float),
        )
    return _loaded(lambda: _load_collision_only(cls, recipe, name), name)


class RecipeUrdf(NamedTuple):
    """Where ``RobotLoader.__init__`` reads a loader class's URDF."""

    model_path: str
    urdf: str


def recipe_urdf(cls: Any) -> RecipeUrdf | None:
    """The URDF of an example-robot-data loader class that keeps ``RobotLoader.__init__``.

    ``None`` for a loader with its own ``__init__`` or an SDF model: only
    running it says what it builds.
    """
    from example_robot_data.utils import RobotLoader, getModelPath

    if cls.__init__ is not RobotLoader.__init__ or not cls.urdf_filename or cls.sdf_filename:
        return None
    relative = join(cls.path, cls.urdf_subpath, cls.urdf_filename)
    with captured_stderr():
        model_path = cls.model_path if cls.model_path is not None else getModelPath(relative)
    return RecipeUrdf(model_path, join(model_path, relative))


def _srdf_path(loader: Any, model_path: str) -> str | None:
    """A loader's SRDF file, or ``None`` (none, or missing from a broken installation).

    From the loader's ``srdf_filename`` (some loaders reset ``srdf_path``).
    """
    if not loader.srdf_filename:
        return None
    path = Path(model_path, loader.path, loader.srdf_subpath, loader.srdf_filename)
    return str(path) if path.is_file() else None


def _load_collision_only(cls: Any, recipe: RecipeUrdf, name: str) -> _ExampleRobot:
    """``RobotLoader.__init__``'s steps for the loader class ``cls``, without the visual meshes."""
    from example_robot_data.utils import readParamsFromSrdf

    model_path, urdf = recipe
    package_dirs = [join(model_path, "../..")]
    root = pin.JointModelFreeFlyer() if cls.free_flyer else None
    model = pin.buildModelFromUrdf(urdf) if root is None else pin.buildModelFromUrdf(urdf, root)
    collision = pin.buildGeomFromUrdf(
        model, urdf, pin.GeometryType.COLLISION, package_dirs=package_dirs
    )
    srdf_path = _srdf_path(cls, model_path)
    if cls.srdf_filename:
        srdf_file = join(model_path, cls.path, cls.srdf_subpath, cls.srdf_filename)
        q0 = readParamsFromSrdf(model, srdf_file, False, cls.has_rotor_parameters, cls.ref_posture)
    else:
        q0 = pin.neutral(model)
    if cls.free_flyer:  # RobotLoader.addFreeFlyerJointLimits
        upper, lower = model.upperPositionLimit, model.lowerPositionLimit
        upper[:7], lower[:7] = 1, -1
        model.upperPositionLimit, model.lowerPositionLimit = upper, lower

    @functools.cache
    def visual() -> pin.GeometryModel:
        def build() -> pin.GeometryModel:
            return pin.buildGeomFromUrdf(
                model, urdf, pin.GeometryType.VISUAL, package_dirs=package_dirs
            )

        return _loaded(build, name)

    return _ExampleRobot(model, collision, visual, srdf_path, np.array(q0, dtype=float))


def example_robot_names() -> list[str]:
    """Names of the example-robot-data models, sorted."""
    from example_robot_data import robots_loader

    return sorted(robots_loader.ROBOTS)


def example_arm(name: str, tip: str, srdf: Srdf | None = None) -> Arm:
    """Build an arm from example-robot-data by name.

    The arm keeps its own joint limits and collision geometry (meshes through
    coal). Joints that are not on the chain from the root to ``tip`` are
    locked at the loader's reference posture. Its self-collision pairs are
    every pair of geometries on different joints minus the pairs its SRDF
    disables; without an SRDF they are computed over random postures, as a
    URDF arm's (cached). A continuous joint becomes a revolute joint of one
    angle without limits (:mod:`ftp.model.continuous`). The loader's reference posture, reduced
    to the chain, becomes :attr:`Arm.reference_posture`.

    Args:
        name: Model name, one of :func:`example_robot_names` (e.g. ``"panda"``).
        tip: Tip frame name (e.g. ``"panda_hand_tcp"``).
        srdf: An SRDF to use instead of the package's (:func:`read_srdf`).

    Raises:
        RobotError: If the name is unknown (the message lists the names) or
            the loader fails.
        FrameNotFound: If ``tip`` is not a frame of the model.
    """
    names = example_robot_names()
    if name not in names:
        raise RobotError(f"unknown example-robot-data model {name!r} (valid: {', '.join(names)})")
    loaded = load_example(name)
    model = pin.Model(loaded.model)
    if not model.existFrame(tip):
        raise FrameNotFound(tip, [f.name for f in model.frames][1:])
    model, collision, off_chain = _lock_joints_off_chain(
        model, loaded.collision.copy(), tip, loaded.reference
    )
    # the reference posture reduced to the chain, one angle per joint (continuous: atan2)
    full = angles_from_configuration(loaded.model, loaded.reference)
    reference = np.array(
        [full[loaded.model.joints[loaded.model.getJointId(j)].idx_v] for j in list(model.names)[1:]]
    )
    model = revolute_model(model).model
    origin = _set_self_collision_pairs(model, collision, loaded.srdf_path, srdf, name)
    return Arm(
        model,
        collision,
        tip,
        name=name,
        visual_model=lambda: off_chain.reduced(loaded.model, loaded.visual().copy()),
        reference_posture=reference,
        self_pairs_origin=origin,
    )
