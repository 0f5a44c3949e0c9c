"""Loading arms: URDF files and strings, xacro files and example-robot-data models.

Like ``robot_descriptions``' ``loaders/pinocchio.py``, this module turns a
robot description into a :class:`~ftp.robot.Robot`: a URDF file
(:func:`load_urdf`) or URDF text (:func:`load_urdf_string`, plain data, so a
worker process can do it), a xacro file expanded by xacrodoc without ROS
(:func:`load_xacro`, :func:`expand_xacro`), an example-robot-data name
(:func:`load_example_robot`), or a task file's ``[robot]`` table
(:func:`load_robot`). What the C++ parsers print to standard error is folded
into the one-line :class:`~ftp.exceptions.RobotError`.

Self-collision pairs are set here: an example-robot-data arm gets every pair
of geometries on different joints minus the pairs its SRDF disables
(adjacent links, pairs that never touch); a URDF or xacro arm has none. Its
joints off the chain from the root to the tip (fingers) are locked.
"""

from __future__ import annotations

import contextlib
import functools
import os
import sys
import tempfile
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import pinocchio as pin

from .exceptions import FrameNotFound, FtpError, RobotError, ShapeError, TaskFileError
from .robot import Robot

__all__ = [
    "RobotSource",
    "example_robot_names",
    "expand_xacro",
    "load_example_robot",
    "load_robot",
    "load_urdf",
    "load_urdf_string",
    "load_xacro",
]


class _NativeStderr:
    text = ""


@contextlib.contextmanager
def _captured_stderr() -> Iterator[_NativeStderr]:
    """Capture what C++ code (urdfdom) writes to file descriptor 2.

    The URDF parser prints its own errors straight to the process's standard
    error; they are captured here and folded into the one-line FtpError.
    """
    captured = _NativeStderr()
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as sink:
        os.dup2(sink.fileno(), 2)
        try:
            yield captured
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            captured.text = sink.read().decode(errors="replace")


def load_urdf(
    path: str | Path,
    tip: str,
    package_dirs: Sequence[str] = (),
    **kwargs: Any,
) -> Robot:
    """Load an arm from a URDF file.

    Args:
        path: The URDF file.
        tip: Tip frame name.
        package_dirs: Directories to resolve ``package://`` mesh paths (the
            file's own directory is searched first).
        **kwargs: Passed to :class:`~ftp.robot.Robot`.

    Raises:
        RobotError: If the file is missing or Pinocchio cannot parse it.
    """
    path = Path(path)
    if not path.is_file():
        raise RobotError(f"URDF file not found: {path}")
    dirs = [str(path.parent), *package_dirs]
    with _captured_stderr() as native:
        try:
            model = pin.buildModelFromUrdf(str(path))
            collision = pin.buildGeomFromUrdf(
                model, str(path), pin.GeometryType.COLLISION, package_dirs=dirs
            )
            visual = pin.buildGeomFromUrdf(
                model, str(path), pin.GeometryType.VISUAL, package_dirs=dirs
            )
        except (RuntimeError, ValueError) as exc:
            error: Exception | None = exc
        else:
            error = None
    if error is not None:
        detail = " ".join((str(error) + " " + native.text).split())
        raise RobotError(f"cannot parse URDF {path}: {detail}") from None
    kwargs.setdefault("name", model.name or path.stem)
    if "urdf_text" not in kwargs:
        kwargs["urdf_text"] = path.read_text()
    kwargs.setdefault("visual_model", visual)
    return Robot(model, collision, tip, **kwargs)


def load_urdf_string(
    urdf_text: str,
    tip: str,
    package_dirs: Sequence[str] = (),
    **kwargs: Any,
) -> Robot:
    """Load an arm from URDF text (plain data, so a worker process can do it).

    Args:
        urdf_text: The URDF XML.
        tip: Tip frame name.
        package_dirs: Directories to resolve ``package://`` mesh paths.
        **kwargs: Passed to :class:`~ftp.robot.Robot`.

    Raises:
        RobotError: If Pinocchio cannot parse the URDF.
    """
    with tempfile.NamedTemporaryFile("w", suffix=".urdf", delete=False) as fh:
        fh.write(urdf_text)
        tmp = fh.name
    try:
        return load_urdf(tmp, tip, package_dirs, urdf_text=urdf_text, **kwargs)
    finally:
        os.unlink(tmp)


def load_xacro(
    path: str | Path,
    tip: str,
    args: dict[str, str] | None = None,
    **kwargs: Any,
) -> Robot:
    """Load an arm from a xacro file, expanded with xacrodoc (no ROS needed).

    Relative ``xacro:include`` file names resolve against the directory of
    ``path``, as ROS xacro resolves them; ``$(find pkg)`` works for any
    package whose ``package.xml`` lies above ``path``.

    Args:
        path: The xacro file.
        tip: Tip frame name.
        args: Values of the file's ``<xacro:arg>`` directives.
        **kwargs: Passed to :class:`~ftp.robot.Robot`.

    Raises:
        RobotError: If the file is missing or xacro expansion fails.
    """
    path = Path(path).resolve()
    if not path.is_file():
        raise RobotError(f"xacro file not found: {path}")
    text = expand_xacro(path, args)
    kwargs.setdefault("name", path.name.split(".")[0])
    return load_urdf_string(text, tip, **kwargs)


@contextlib.contextmanager
def _working_directory(directory: Path) -> Iterator[None]:
    """Run a block in ``directory`` (xacrodoc resolves includes against it)."""
    saved = os.getcwd()
    os.chdir(directory)
    try:
        yield
    finally:
        os.chdir(saved)


def expand_xacro(path: str | Path, args: dict[str, str] | None = None) -> str:
    """Expand a xacro file to URDF text with xacrodoc.

    Raises:
        RobotError: If expansion fails (the message carries xacro's reason).
    """
    from xacrodoc import XacroDoc

    path = Path(path).resolve()
    try:
        with _working_directory(path.parent):
            doc = XacroDoc.from_file(str(path), subargs=dict(args or {}))
            return str(doc.to_urdf_string())
    except Exception as exc:  # xacro and xacrodoc raise assorted types
        detail = " ".join(str(exc).split())
        raise RobotError(f"cannot expand xacro {path}: {detail}") from None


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
    model: pin.Model, collision: pin.GeometryModel, srdf_path: str | None
) -> None:
    """Replace the pairs of ``collision`` by the arm's self-collision pairs.

    Every pair of geometries on different joints
    (``GeometryModel.addAllCollisionPairs``), minus the pairs the SRDF's
    ``disable_collisions`` entries name (adjacent links, pairs that never
    touch). Without an SRDF the arm gets no self pairs: which links touch by
    design is unknown then.
    """
    collision.removeAllCollisionPairs()
    if srdf_path is None:
        return
    collision.addAllCollisionPairs()
    pin.removeCollisionPairs(model, collision, srdf_path, False)


@dataclass(frozen=True)
class _ExampleRobot:
    """What one example-robot-data loader delivers (cached, copied on use)."""

    model: pin.Model
    collision: pin.GeometryModel
    visual: pin.GeometryModel
    srdf_path: str | None
    reference: np.ndarray


@functools.lru_cache(maxsize=8)
def _load_example(name: str) -> _ExampleRobot:
    """Run the example-robot-data loader ``name`` once (meshes are parsed here)."""
    from example_robot_data import robots_loader

    with _captured_stderr() as native:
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


def load_example_robot(name: str, tip: str, **kwargs: Any) -> Robot:
    """Load an arm from example-robot-data by name.

    The arm keeps its own joint limits and collision geometry (meshes through
    coal). Joints that are not on the chain from the root to ``tip`` are
    locked at the loader's reference posture. Its self-collision pairs are
    every pair of geometries on different joints minus the pairs its SRDF
    disables (none without an SRDF). The loader's reference posture, reduced
    to the chain, becomes :attr:`Robot.reference_posture`.

    Args:
        name: Model name, one of :func:`example_robot_names` (e.g. ``"panda"``).
        tip: Tip frame name (e.g. ``"panda_hand_tcp"``).
        **kwargs: Passed to :class:`~ftp.robot.Robot`.

    Raises:
        RobotError: If the name is unknown (the message lists the names) or
            the loader fails.
        FrameNotFound: If ``tip`` is not a frame of the model.
    """
    names = example_robot_names()
    if name not in names:
        raise RobotError(f"unknown example-robot-data model {name!r} (valid: {', '.join(names)})")
    loaded = _load_example(name)
    model = pin.Model(loaded.model)
    if not model.existFrame(tip):
        raise FrameNotFound(tip, [f.name for f in model.frames][1:])
    model, collision, visual = _lock_joints_off_chain(
        model, loaded.collision.copy(), loaded.visual.copy(), tip, loaded.reference
    )
    _set_self_collision_pairs(model, collision, loaded.srdf_path)
    reference = np.array(
        [
            loaded.reference[loaded.model.joints[loaded.model.getJointId(j)].idx_q]
            for j in list(model.names)[1:]
        ]
    )
    kwargs.setdefault("name", name)
    kwargs.setdefault("visual_model", visual)
    kwargs.setdefault("reference_posture", reference)
    return Robot(model, collision, tip, **kwargs)


class RobotSource(Protocol):
    """Where a task's robot comes from (:class:`ftp.task.RobotSpec`).

    Attributes:
        source: ``"urdf"``, ``"xacro"`` or ``"model"``.
        location: Absolute file path, or the example-robot-data name.
        tip: Tip frame name.
    """

    @property
    def source(self) -> str:
        """``"urdf"``, ``"xacro"`` or ``"model"``."""
        ...

    @property
    def location(self) -> str:
        """Absolute file path, or the example-robot-data name."""
        ...

    @property
    def tip(self) -> str:
        """Tip frame name."""
        ...


def load_robot(spec: RobotSource, file: str | None = None, **robot_kwargs: Any) -> Robot:
    """Load a task's robot and check that it is redundant for its task space.

    Args:
        spec: The task's ``[robot]`` table (source, location, tip).
        file: The task file, for messages.
        **robot_kwargs: Passed to :class:`~ftp.robot.Robot` (task space, tool
            orientation, limits, obstacles, clearance).

    Raises:
        TaskFileError: If the robot cannot be loaded (wraps the cause; the
            field is ``robot.tip``, ``limits.lower``/``limits.upper`` or
            ``robot.<source>``), or has no more joints than task dimensions
            (``task.space``).
    """
    try:
        if spec.source == "urdf":
            robot = load_urdf(spec.location, spec.tip, **robot_kwargs)
        elif spec.source == "xacro":
            robot = load_xacro(spec.location, spec.tip, **robot_kwargs)
        else:
            robot = load_example_robot(spec.location, spec.tip, **robot_kwargs)
    except FrameNotFound as exc:
        raise TaskFileError(file, "robot.tip", str(exc), exc.frames) from None
    except ShapeError as exc:
        field_name = exc.name if exc.name.startswith("limits.") else f"robot.{spec.source}"
        raise TaskFileError(file, field_name, str(exc)) from None
    except FtpError as exc:
        raise TaskFileError(file, f"robot.{spec.source}", str(exc)) from None
    if robot.m >= robot.n:
        raise TaskFileError(
            file,
            "task.space",
            f"space {robot.space.name!r} has dimension {robot.m} but the arm has "
            f"only {robot.n} joints: it needs at least {robot.m + 1} for "
            "redundancy",
        )
    return robot
