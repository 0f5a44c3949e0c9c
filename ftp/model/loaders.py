"""Loading arms: a robot source resolved to URDF text, then one build of the arm.

Like ``robot_descriptions``' ``loaders/pinocchio.py``, this module turns a
robot description into an :class:`~ftp.model.arm.Arm`: a URDF file
(:func:`urdf_arm`), URDF text (:func:`urdf_string_arm`, plain data, so a
worker process can do it), a xacro file expanded without ROS
(:func:`xacro_arm`, :mod:`ftp.model.expansion`), an example-robot-data name
(:func:`~ftp.model.example.example_arm`); a task file's ``[robot]`` table is
:mod:`ftp.model.task_robot`. The first three go through one build from URDF
text (meshes checked, Pinocchio's models, self pairs). ``load_urdf``,
``load_urdf_string``, ``load_xacro`` and ``load_example_robot`` place the
arm in a task's world (:class:`~ftp.model.robot.Robot`). What the C++ parsers print to standard
error is folded into the one-line :class:`~ftp.exceptions.RobotError`.

Robot files are untrusted by default: a xacro file is expanded safely
(:mod:`ftp.model.xacro_safe`: no Python, no environment, within a budget), and
included files and meshes must lie in the robot file's folder tree or a
known package directory, within the size limits of :mod:`ftp.model.places`.
``trusted=True`` (``[robot] trusted = true``, ``--trust-robot-files``) lifts
all of this and says so on standard error.

Self-collision pairs are set here (:mod:`ftp.model.self_collision`): an arm with
an SRDF (``srdf=``, ``[robot] srdf``; example-robot-data's own otherwise)
gets every pair of geometries on different, non-adjacent links minus the
pairs its ``disable_collisions`` entries name; a URDF or xacro arm without
one gets the pairs MoveIt's setup assistant would keep, computed over random
postures once per robot and cached. Where they came from is
``arm.self_pairs_origin``. An example-robot-data arm's joints off the chain
from the root to the tip (fingers) are locked.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TypeVar

import pinocchio as pin

from ..exceptions import (
    RobotError,
    SrdfRefused,
)
from .arm import Arm
from .continuous import revolute_model
from .example import example_arm, example_robot_names
from .expansion import expand_xacro
from .native import captured_stderr
from .places import (
    MAX_MESH_BYTES,
    MAX_MESH_TOTAL_BYTES,
    MAX_ROBOT_FILE_BYTES,
    MAX_URDF_BYTES,
    Place,
    check_meshes,
    checked_file,
    read_robot_file,
    robot_place,
    say_trusted,
)
from .robot import Robot
from .self_collision import (
    MAX_SRDF_BYTES,
    SelfPairs,
    Srdf,
    SrdfError,
    apply_pairs,
    cached_sampled_pairs,
    pair_indices,
    srdf_disabled_links,
    srdf_pairs,
)
from .urdf_check import check_urdf_text

__all__ = [
    "MAX_MESH_BYTES",
    "MAX_MESH_TOTAL_BYTES",
    "MAX_ROBOT_FILE_BYTES",
    "MAX_URDF_BYTES",
    "example_arm",
    "example_robot_names",
    "expand_xacro",
    "load_example_robot",
    "load_urdf",
    "load_urdf_string",
    "load_xacro",
    "read_srdf",
    "urdf_arm",
    "urdf_string_arm",
    "xacro_arm",
]


_Built = TypeVar("_Built")


def _build_models(
    urdf_text: str,
    dirs: Sequence[str],
    where: str,
    recheck: Callable[[], None] | None = None,
) -> tuple[pin.Model, pin.GeometryModel, Callable[[], pin.GeometryModel]]:
    """Model and collision geometry from URDF text (meshes looked up in ``dirs``), visuals later.

    Continuous joints become revolute joints of one angle without limits
    (:func:`~ftp.model.continuous.revolute_model`) before the geometry is built.
    The third result builds the visual geometry when a viewer first asks
    (visual meshes take most of a load's time and only a viewer reads them);
    ``recheck`` runs first there: the mesh checks again (:func:`check_meshes`),
    since a file may have changed since the load checked it.
    """
    check_urdf_text(urdf_text, where)  # every URDF passes here: bounded, before Pinocchio
    model = _parsed(
        lambda: revolute_model(pin.buildModelFromXML(urdf_text)).model, urdf_text, where
    )
    collision = _parsed(
        lambda: pin.buildGeomFromUrdfString(
            model, urdf_text, pin.GeometryType.COLLISION, package_dirs=list(dirs)
        ),
        urdf_text,
        where,
    )

    def visual() -> pin.GeometryModel:
        if recheck is not None:
            recheck()
        return _parsed(
            lambda: pin.buildGeomFromUrdfString(
                model, urdf_text, pin.GeometryType.VISUAL, package_dirs=list(dirs)
            ),
            urdf_text,
            where,
        )

    return model, collision, visual


def _parsed(build: Callable[[], _Built], urdf_text: str, where: str) -> _Built:
    """``build()``, Pinocchio's errors and urdfdom's output as one :class:`RobotError`."""
    with captured_stderr() as native:
        try:
            result = build()
        except (RuntimeError, ValueError) as exc:
            error: Exception | None = exc
        else:
            error = None
    if error is not None:
        detail = _urdfdom_detail(error, native.text, urdf_text)
        raise RobotError(f"cannot parse URDF {where}: {detail}")
    return result


#: urdfdom's own source locations ("at line 243 in .../model.cpp"): not the user's file.
_NATIVE_LOCATION = re.compile(r"\s*at line \d+ in \S+\.(?:cpp|hpp|h)\b")
_NATIVE_NOISE = re.compile(r"The XML stream does not contain a valid URDF model\.\s*|Error:\s*")
_NAMED_ELEMENT = re.compile(r"\b(Joint|Link|Material)\s+\[([^\]]+)\]", re.IGNORECASE)


def _urdfdom_detail(error: Exception, native: str, urdf_text: str) -> str:
    """What urdfdom and Pinocchio said, without their C++ source locations.

    When the message names a joint or link, the line of its element in the
    URDF text is added (urdfdom reports only its own source lines).
    """
    text = _NATIVE_LOCATION.sub("", " ".join((native + " " + str(error)).split()))
    parts = [" ".join(p.split()) for p in _NATIVE_NOISE.split(text)]
    text = "; ".join(p for p in parts if p) or "not a valid URDF model"
    named = _NAMED_ELEMENT.search(text)
    if named:
        kind, name = named.group(1).lower(), named.group(2)
        element = re.search(rf"<{kind}\b[^>]*\bname\s*=\s*[\"']{re.escape(name)}[\"']", urdf_text)
        if element:
            line = urdf_text.count("\n", 0, element.start()) + 1
            text += f" (the {kind} {name!r} at line {line})"
    return text


def urdf_arm(
    path: str | Path,
    tip: str,
    package_dirs: Sequence[str] = (),
    trusted: bool = False,
    srdf: str | Path | Srdf | None = None,
) -> Arm:
    """Build an arm from a URDF file.

    Unless ``trusted``, the file must be at most :data:`MAX_ROBOT_FILE_BYTES`
    and every mesh must resolve inside the file's folder tree or a package
    directory (``package_dirs``, example-robot-data's), at most
    :data:`MAX_MESH_BYTES` each and :data:`MAX_MESH_TOTAL_BYTES` in all.

    Args:
        path: The URDF file.
        tip: Tip frame name.
        package_dirs: Directories to resolve ``package://`` mesh paths (the
            file's own directory is searched first).
        trusted: Skip the path and size checks (and say so on stderr).
        srdf: The arm's SRDF (a file, checked as the URDF's meshes are, or
            one already read); without it the self pairs are computed
            (:func:`~ftp.model.self_collision.cached_sampled_pairs`).

    Raises:
        RobotError: If the file is missing, too large, refers to a mesh
            outside its place, Pinocchio cannot parse it, or the SRDF is
            refused.
    """
    path = Path(path)
    if not path.is_file():
        raise RobotError(f"URDF file not found: {path}")
    place = robot_place(path, package_dirs)
    if trusted:
        say_trusted(str(path), "loaded without path or size checks")
        text = path.read_text()
    else:
        text = read_robot_file(path, place, "URDF file")
    return _text_arm(text, tip, place, trusted, _srdf_of(srdf, place, trusted), path.stem)


def load_urdf(
    path: str | Path,
    tip: str,
    package_dirs: Sequence[str] = (),
    trusted: bool = False,
    srdf: str | Path | Srdf | None = None,
    **world: Any,
) -> Robot:
    """Load an arm from a URDF file (:func:`urdf_arm`) into a task's world.

    Args:
        path: The URDF file.
        tip: Tip frame name.
        package_dirs: Directories to resolve ``package://`` mesh paths.
        trusted: Skip the path and size checks (and say so on stderr).
        srdf: The arm's SRDF, as for :func:`urdf_arm`.
        **world: Passed to :class:`~ftp.model.robot.Robot` (task space, tool
            orientation, limits, obstacles, clearance).

    Raises:
        RobotError: As :func:`urdf_arm`.
    """
    return Robot(urdf_arm(path, tip, package_dirs, trusted, srdf), **world)


def urdf_string_arm(
    urdf_text: str,
    tip: str,
    package_dirs: Sequence[str] = (),
    trusted: bool = False,
    srdf: str | Path | Srdf | None = None,
) -> Arm:
    """Build an arm from URDF text (plain data, so a worker process can do it).

    Unless ``trusted``, meshes must resolve inside ``package_dirs`` (or
    example-robot-data's package), with the size limits of :func:`urdf_arm`.

    Args:
        urdf_text: The URDF XML.
        tip: Tip frame name.
        package_dirs: Directories to resolve ``package://`` and relative mesh paths.
        trusted: Skip the path and size checks.
        srdf: The arm's SRDF, as for :func:`urdf_arm`.

    Raises:
        RobotError: If a mesh or the SRDF is refused or Pinocchio cannot
            parse the URDF.
    """
    place = robot_place(None, package_dirs)
    return _text_arm(urdf_text, tip, place, trusted, _srdf_of(srdf, place, trusted), None)


def load_urdf_string(
    urdf_text: str,
    tip: str,
    package_dirs: Sequence[str] = (),
    trusted: bool = False,
    srdf: str | Path | Srdf | None = None,
    **world: Any,
) -> Robot:
    """Load an arm from URDF text (:func:`urdf_string_arm`) into a task's world.

    Args:
        urdf_text: The URDF XML.
        tip: Tip frame name.
        package_dirs: Directories to resolve ``package://`` and relative mesh paths.
        trusted: Skip the path and size checks.
        srdf: The arm's SRDF, as for :func:`urdf_arm`.
        **world: Passed to :class:`~ftp.model.robot.Robot`.

    Raises:
        RobotError: As :func:`urdf_string_arm`.
    """
    return Robot(urdf_string_arm(urdf_text, tip, package_dirs, trusted, srdf), **world)


def _text_arm(
    urdf_text: str, tip: str, place: Place, trusted: bool, srdf: Srdf | None, name: str | None
) -> Arm:
    """The one build of an arm from URDF text: meshes checked, models, self pairs."""
    if not trusted:
        check_meshes(urdf_text, place)
    recheck = None if trusted else (lambda: check_meshes(urdf_text, place))
    model, collision, visual = _build_models(
        urdf_text, place.search_dirs, place.robot_file, recheck
    )
    pairs = _set_urdf_self_pairs(model, collision, urdf_text, srdf)
    return Arm(
        model,
        collision,
        tip,
        name=name or model.name or "robot",
        urdf_text=urdf_text,
        visual_model=visual,
        self_pairs_origin=pairs.origin,
    )


def read_srdf(path: str | Path, place_roots: Sequence[Path] = (), trusted: bool = False) -> Srdf:
    """Read an SRDF as data: size-capped, inside ``place_roots`` unless ``trusted``.

    Args:
        path: The SRDF file.
        place_roots: Directories it must lie in (resolved).
        trusted: Skip the place and size checks.

    Raises:
        SrdfRefused: If it is missing, outside the roots, larger than
            :data:`~ftp.model.self_collision.MAX_SRDF_BYTES`, or not an SRDF.
    """
    path = Path(path)
    place = Place(str(path), tuple(Path(r).resolve() for r in place_roots), (), {})
    try:
        if trusted:
            say_trusted(str(path), "read without path or size checks")
        else:
            checked_file(place, "SRDF", str(path), path, MAX_SRDF_BYTES)
        with path.open("rb") as fh:
            data = fh.read(MAX_SRDF_BYTES + 1)
        if len(data) > MAX_SRDF_BYTES and not trusted:
            raise SrdfRefused(f"SRDF {path} is larger than {MAX_SRDF_BYTES >> 20} MB")
        return Srdf(str(path), frozenset(srdf_disabled_links(data.decode())))
    except SrdfRefused:
        raise
    except RobotError as exc:
        raise SrdfRefused(str(exc)) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SrdfRefused(f"cannot read SRDF {path}: {exc}") from None
    except SrdfError as exc:
        raise SrdfRefused(f"SRDF {path}: {exc}") from None


def _srdf_of(srdf: str | Path | Srdf | None, place: Place, trusted: bool) -> Srdf | None:
    """The SRDF argument of a loader, read within the robot's place."""
    if srdf is None or isinstance(srdf, Srdf):
        return srdf
    return read_srdf(srdf, place.roots, trusted)


def _set_urdf_self_pairs(
    model: pin.Model, collision: pin.GeometryModel, urdf_text: str, srdf: Srdf | None
) -> SelfPairs:
    """Set the self pairs of a URDF or xacro arm: from its SRDF, else computed (cached)."""
    if srdf is not None:
        pairs = srdf_pairs(model, collision, srdf)
    else:
        pairs = cached_sampled_pairs(model, collision, urdf_text)
    apply_pairs(collision, pair_indices(collision, pairs))
    return pairs


def xacro_arm(
    path: str | Path,
    tip: str,
    args: dict[str, str] | None = None,
    package_dirs: Sequence[str] = (),
    trusted: bool = False,
    srdf: str | Path | Srdf | None = None,
) -> Arm:
    """Build an arm from a xacro file, expanded with xacrodoc (no ROS needed).

    Relative ``xacro:include`` file names resolve against the directory of
    the including file, as ROS xacro resolves them. Unless ``trusted``, the
    expansion is safe (:func:`expand_xacro`) and the meshes of the result are
    checked as :func:`urdf_arm` checks them.

    Args:
        path: The xacro file.
        tip: Tip frame name.
        args: Values of the file's ``<xacro:arg>`` directives.
        package_dirs: Package directories (``$(find pkg)``, ``package://``).
        trusted: Full xacro (Python expressions, any file), said on stderr.
        srdf: The arm's SRDF, as for :func:`urdf_arm`.

    Raises:
        RobotError: If the file is missing, xacro expansion fails or is
            refused, or a mesh is refused.
    """
    path = Path(path).resolve()
    if not path.is_file():
        raise RobotError(f"xacro file not found: {path}")
    text = expand_xacro(path, args, package_dirs, trusted)
    place = robot_place(path, package_dirs)
    srdf_read = _srdf_of(srdf, place, trusted)
    return _text_arm(text, tip, place, trusted, srdf_read, path.name.split(".")[0])


def load_xacro(
    path: str | Path,
    tip: str,
    args: dict[str, str] | None = None,
    package_dirs: Sequence[str] = (),
    trusted: bool = False,
    srdf: str | Path | Srdf | None = None,
    **world: Any,
) -> Robot:
    """Load an arm from a xacro file (:func:`xacro_arm`) into a task's world.

    Args:
        path: The xacro file.
        tip: Tip frame name.
        args: Values of the file's ``<xacro:arg>`` directives.
        package_dirs: Package directories (``$(find pkg)``, ``package://``).
        trusted: Full xacro (Python expressions, any file), said on stderr.
        srdf: The arm's SRDF, as for :func:`urdf_arm`.
        **world: Passed to :class:`~ftp.model.robot.Robot`.

    Raises:
        RobotError: As :func:`xacro_arm`.
    """
    return Robot(xacro_arm(path, tip, args, package_dirs, trusted, srdf), **world)


def load_example_robot(name: str, tip: str, srdf: Srdf | None = None, **world: Any) -> Robot:
    """Load an arm from example-robot-data (:func:`example_arm`) into a task's world.

    Args:
        name: Model name, one of :func:`example_robot_names` (e.g. ``"panda"``).
        tip: Tip frame name (e.g. ``"panda_hand_tcp"``).
        srdf: An SRDF to use instead of the package's (:func:`read_srdf`).
        **world: Passed to :class:`~ftp.model.robot.Robot` (task space, tool
            orientation, limits, obstacles, clearance).

    Raises:
        RobotError: As :func:`example_arm`.
        FrameNotFound: If ``tip`` is not a frame of the model.
    """
    return Robot(example_arm(name, tip, srdf), **world)
