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
from dataclasses import dataclass
from pathlib import Path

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

__all__ = ["example_arm", "example_robot_names", "load_example"]


def _lock_joints_off_chain(
    model: pin.Model,
    collision: pin.GeometryModel,
    visual: pin.GeometryModel,
    tip: str,
    q_lock: np.ndarray | None = None,
) -> tuple[pin.Model, pin.GeometryModel, pin.GeometryModel]:
    """Reduce a model to the chain of joints from the root to ``tip``.

    Joints off that chain (gripper fingers, other branches) are locked with
    ``pin.buildReducedModel`` at ``q_lock`` (the neutral posture when
    ``None``). Frames, and the geometry of the locked links, are kept.
    """
    frame = model.frames[model.getFrameId(tip)]
    chain = set()
    joint = int(frame.parentJoint)
    while joint > 0:
        chain.add(joint)
        joint = int(model.parents[joint])
    locked = [j for j in range(1, model.njoints) if j not in chain]
    if not locked:
        return model, collision, visual
    q0 = pin.neutral(model) if q_lock is None else np.asarray(q_lock, dtype=float)
    reduced, (geom, vis) = pin.buildReducedModel(model, [collision, visual], locked, q0)
    return reduced, geom, vis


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
    """What one example-robot-data loader delivers (cached, copied on use)."""

    model: pin.Model
    collision: pin.GeometryModel
    visual: pin.GeometryModel
    srdf_path: str | None
    reference: np.ndarray


@functools.lru_cache(maxsize=8)
def load_example(name: str) -> _ExampleRobot:
    """Run the example-robot-data loader ``name`` once (meshes are parsed here)."""
    from example_robot_data import robots_loader

    with captured_stderr() as native:
        try:
            inst = robots_loader.loader(name)
        except Exception as exc:  # the loaders raise assorted types (OSError, ValueError)
            error: Exception | None = exc
        else:
            error = None
    if error is not None:
        detail = " ".join((str(error) + " " + native.text).split())
        raise RobotError(f"cannot load example-robot-data model {name!r}: {detail}") from None
    srdf_path = None
    if inst.srdf_filename:  # from the class: some loaders reset inst.srdf_path
        srdf_path = str(Path(inst.model_path, inst.path, inst.srdf_subpath, inst.srdf_filename))
        if not Path(srdf_path).is_file():  # pragma: no cover - a broken installation
            srdf_path = None
    wrapper = inst.robot
    return _ExampleRobot(
        wrapper.model,
        wrapper.collision_model,
        wrapper.visual_model,
        srdf_path,
        np.array(wrapper.q0, dtype=float),
    )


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
    model, collision, visual = _lock_joints_off_chain(
        model, loaded.collision.copy(), loaded.visual.copy(), tip, loaded.reference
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
        visual_model=visual,
        reference_posture=reference,
        self_pairs_origin=origin,
    )
