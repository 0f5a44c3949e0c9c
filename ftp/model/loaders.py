"""Loading arms: URDF files and strings, xacro files and example-robot-data models.

Like ``robot_descriptions``' ``loaders/pinocchio.py``, this module turns a
robot description into a :class:`~ftp.model.robot.Robot`: a URDF file
(:func:`load_urdf`) or URDF text (:func:`load_urdf_string`, plain data, so a
worker process can do it), a xacro file expanded by xacrodoc without ROS
(:func:`load_xacro`, :func:`expand_xacro`), an example-robot-data name
(:func:`load_example_robot`), or a task file's ``[robot]`` table
(:func:`load_robot`). What the C++ parsers print to standard error is folded
into the one-line :class:`~ftp.exceptions.RobotError`.

Robot files are untrusted by default: a xacro file is expanded safely
(:mod:`ftp.model.xacro_safe`: no Python, no environment, within a budget), and
included files and meshes must lie in the robot file's folder tree or a
known package directory, within the size limits below. ``trusted=True``
(``[robot] trusted = true``, ``--trust-robot-files``) lifts all of this and
says so on standard error.

Self-collision pairs are set here (:mod:`ftp.model.self_collision`): an arm with
an SRDF (``srdf=``, ``[robot] srdf``; example-robot-data's own otherwise)
gets every pair of geometries on different, non-adjacent links minus the
pairs its ``disable_collisions`` entries name; a URDF or xacro arm without
one gets the pairs MoveIt's setup assistant would keep, computed over random
postures once per robot and cached. Where they came from is
``robot.world.self_pairs_origin``. An example-robot-data arm's joints off
the chain from the root to the tip (fingers) are locked.
"""

from __future__ import annotations

import contextlib
import functools
import os
import re
import sys
import tempfile
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol
from xml.etree import ElementTree

import numpy as np
import pinocchio as pin

from ..exceptions import FrameNotFound, FtpError, RobotError, ShapeError, TaskFileError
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
from .task_space import redundancy_hint
from .urdf_check import check_urdf_text
from .xacro_safe import Budget, XacroRefused, restricted_xacro, xacro_lock

__all__ = [
    "MAX_MESH_BYTES",
    "MAX_MESH_TOTAL_BYTES",
    "MAX_ROBOT_FILE_BYTES",
    "MAX_URDF_BYTES",
    "RobotSource",
    "example_robot_names",
    "expand_xacro",
    "load_example_robot",
    "load_robot",
    "load_urdf",
    "load_urdf_string",
    "load_xacro",
    "robot_text",
    "read_srdf",
]

MAX_ROBOT_FILE_BYTES = 10 << 20  # a URDF or xacro file, and each file it includes
MAX_URDF_BYTES = 20 << 20  # the URDF a xacro file expands to (characters)
MAX_MESH_BYTES = 20 << 20  # each mesh file a URDF refers to
MAX_MESH_TOTAL_BYTES = 64 << 20  # all mesh references of one URDF together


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


_TRUST_HINT = (
    "refused in safe mode; for your own files set [robot] trusted = true "
    "or pass --trust-robot-files"
)


@dataclass(frozen=True)
class _Place:
    """Where a robot file may reach: its folder tree and the known package directories.

    Attributes:
        robot_file: The robot file (or ``"<urdf text>"``), for messages.
        roots: Resolved directories that included files and meshes must lie in.
        search_dirs: Directories ``package://`` and relative mesh names are
            looked up in, in Pinocchio's order (the first that has the file).
        packages: Package name -> directory, for ``$(find pkg)``.
    """

    robot_file: str
    roots: tuple[Path, ...]
    search_dirs: tuple[str, ...]
    packages: dict[str, str]

    def inside(self, path: Path) -> bool:
        """Whether ``path`` (resolved) lies in one of the roots."""
        return any(path == root or path.is_relative_to(root) for root in self.roots)

    def where(self) -> str:
        return ", ".join(str(r) for r in self.roots) or "none"


@functools.lru_cache(maxsize=1)
def _example_robot_data_package() -> Path | None:
    """The ``example-robot-data`` package directory (``package://example-robot-data/...``)."""
    try:
        from example_robot_data.robots_loader import getModelPath

        return Path(getModelPath("panda_description/urdf/panda.urdf")).resolve().parent
    except Exception:  # pragma: no cover - example-robot-data is a dependency
        return None


def _place(robot_file: Path | None, package_dirs: Sequence[str | Path]) -> _Place:
    """The folder tree of ``robot_file`` plus the package directories the loader knows.

    A directory ``D`` of ``package_dirs`` holds packages (``package://X/...``
    is ``D/X/...``, as for Pinocchio) and may be a package itself (``X`` =
    its name); example-robot-data's package is always known.
    """
    roots: list[Path] = []
    search: list[str] = []
    packages: dict[str, str] = {}
    if robot_file is not None:
        roots.append(robot_file.parent.resolve())
        search.append(str(robot_file.parent))
    dirs = [Path(d).resolve() for d in package_dirs]
    for d in dirs:
        roots.append(d)
        search.append(str(d))
        with contextlib.suppress(OSError):
            for child in sorted(d.iterdir())[:10_000]:
                if child.is_dir():
                    packages.setdefault(child.name, str(child))
    for d in dirs:
        packages.setdefault(d.name, str(d))
        search.append(str(d.parent))
    erd = _example_robot_data_package()
    if erd is not None:
        roots.append(erd)
        search.append(str(erd.parent))
        packages.setdefault(erd.name, str(erd))
    name = str(robot_file) if robot_file is not None else "<urdf text>"
    return _Place(name, tuple(roots), tuple(search), packages)


def _checked_file(place: _Place, what: str, reference: str, path: Path, limit: int) -> int:
    """The size of ``path`` after checking it lies inside ``place`` and is small enough."""
    try:
        real = path.resolve(strict=True)
    except (OSError, RuntimeError):
        raise RobotError(f"{place.robot_file}: {what} {reference!r} not found ({path})") from None
    if not place.inside(real):
        raise RobotError(
            f"{place.robot_file}: {what} {reference!r} resolves to {real}, outside the robot's "
            f"folder and the known package directories ({place.where()}); {_TRUST_HINT}"
        )
    if not real.is_file():
        raise RobotError(f"{place.robot_file}: {what} {reference!r} is not a regular file ({real})")
    size = real.stat().st_size
    if size > limit:
        raise RobotError(
            f"{place.robot_file}: {what} {reference!r} is {size / 2**20:.1f} MB, more than the "
            f"{limit / 2**20:g} MB allowed ({real}); {_TRUST_HINT}"
        )
    return size


def _local(name: str) -> str:
    """An XML tag or attribute name without its ``{namespace}``."""
    return name.rpartition("}")[2]


_DOCTYPE = re.compile(r"<!\s*(DOCTYPE|ENTITY)", re.IGNORECASE)


def _refuse_doctype(text: str, where: str) -> None:
    """Refuse DTDs: entities expand (a small file, gigabytes of text); robots need none."""
    if _DOCTYPE.search(text):
        raise RobotError(
            f"{where}: a DOCTYPE or ENTITY declaration (entities are not expanded in safe "
            f"mode; robot files need none); {_TRUST_HINT}"
        )


def _read_robot_file(path: Path, place: _Place, what: str) -> str:
    """The text of a robot file, refused when it is larger than :data:`MAX_ROBOT_FILE_BYTES`."""
    _checked_file(place, what, str(path), path, MAX_ROBOT_FILE_BYTES)
    try:
        with path.open("rb") as fh:
            data = fh.read(MAX_ROBOT_FILE_BYTES + 1)
        return data.decode().replace("\r\n", "\n").replace("\r", "\n")  # as read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise RobotError(f"cannot read {what} {path}: {exc}") from None


def _mesh_path(reference: str, place: _Place) -> Path | None:
    """The file Pinocchio opens for a mesh ``filename`` (its lookup rule), or ``None``."""
    scheme, sep, rest = reference.partition("://")
    if sep and scheme in ("package", "model"):
        candidates = [f"{d}/{rest}" for d in place.search_dirs]
    elif sep and scheme == "file":
        candidates = [rest]
    elif sep:
        raise RobotError(
            f"{place.robot_file}: mesh {reference!r}: unknown scheme {scheme!r} "
            "(valid: package, file)"
        )
    elif not os.path.isabs(reference):
        candidates = [f"{d}/{reference}" for d in place.search_dirs]
    else:
        candidates = [reference]
    for candidate in candidates:
        if os.path.exists(candidate):
            return Path(candidate)
    return None


def _check_meshes(urdf_text: str, place: _Place) -> None:
    """Refuse mesh (and texture) files outside ``place``, too large, or too many bytes in all.

    Raises:
        RobotError: Naming the robot file and the offending file name.
    """
    if len(urdf_text) > MAX_URDF_BYTES:
        raise RobotError(
            f"{place.robot_file}: the URDF has {len(urdf_text)} characters, more than "
            f"{MAX_URDF_BYTES} allowed; {_TRUST_HINT}"
        )
    _refuse_doctype(urdf_text, place.robot_file)
    try:
        root = ElementTree.fromstring(urdf_text)
    except ElementTree.ParseError as exc:
        raise RobotError(f"cannot parse URDF {place.robot_file}: {exc}") from None
    total = 0
    for element in root.iter():
        tag = _local(element.tag)  # urdfdom ignores XML namespaces: so must this check
        names = {_local(key): value for key, value in element.attrib.items()}
        if tag not in ("mesh", "texture") or "filename" not in names:
            continue
        reference = names["filename"]
        path = _mesh_path(reference, place)
        if path is None:
            raise RobotError(
                f"{place.robot_file}: mesh {reference!r} not found "
                f"(looked in {', '.join(place.search_dirs) or 'no directory'})"
            )
        total += _checked_file(place, tag, reference, path, MAX_MESH_BYTES)
        if total > MAX_MESH_TOTAL_BYTES:
            raise RobotError(
                f"{place.robot_file}: its meshes add up to more than "
                f"{MAX_MESH_TOTAL_BYTES / 2**20:g} MB (at {reference!r}); {_TRUST_HINT}"
            )


def _say_trusted(robot_file: str, how: str) -> None:
    print(f"ftp: robot file {robot_file} {how} (trusted)", file=sys.stderr, flush=True)


def _build_models(
    urdf_text: str, dirs: Sequence[str], where: str
) -> tuple[pin.Model, pin.GeometryModel, pin.GeometryModel]:
    """Model, collision and visual geometry from URDF text (meshes looked up in ``dirs``)."""
    check_urdf_text(urdf_text, where)  # every URDF passes here: bounded, before Pinocchio
    with _captured_stderr() as native:
        try:
            model = pin.buildModelFromXML(urdf_text)
            collision = pin.buildGeomFromUrdfString(
                model, urdf_text, pin.GeometryType.COLLISION, package_dirs=list(dirs)
            )
            visual = pin.buildGeomFromUrdfString(
                model, urdf_text, pin.GeometryType.VISUAL, package_dirs=list(dirs)
            )
        except (RuntimeError, ValueError) as exc:
            error: Exception | None = exc
        else:
            error = None
    if error is not None:
        detail = _urdfdom_detail(error, native.text, urdf_text)
        raise RobotError(f"cannot parse URDF {where}: {detail}")
    return model, collision, visual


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


def load_urdf(
    path: str | Path,
    tip: str,
    package_dirs: Sequence[str] = (),
    trusted: bool = False,
    srdf: str | Path | Srdf | None = None,
    **kwargs: Any,
) -> Robot:
    """Load an arm from a URDF file.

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
        **kwargs: Passed to :class:`~ftp.model.robot.Robot`.

    Raises:
        RobotError: If the file is missing, too large, refers to a mesh
            outside its place, Pinocchio cannot parse it, or the SRDF is
            refused.
    """
    path = Path(path)
    if not path.is_file():
        raise RobotError(f"URDF file not found: {path}")
    place = _place(path, package_dirs)
    if trusted:
        _say_trusted(str(path), "loaded without path or size checks")
        text = kwargs.pop("urdf_text", None) or path.read_text()
    else:
        text = kwargs.pop("urdf_text", None) or _read_robot_file(path, place, "URDF file")
        _check_meshes(text, place)
    model, collision, visual = _build_models(text, place.search_dirs, str(path))
    pairs = _set_urdf_self_pairs(model, collision, text, _srdf_of(srdf, place, trusted))
    kwargs.setdefault("name", model.name or path.stem)
    kwargs["urdf_text"] = text
    kwargs.setdefault("visual_model", visual)
    return _with_origin(Robot(model, collision, tip, **kwargs), pairs)


def load_urdf_string(
    urdf_text: str,
    tip: str,
    package_dirs: Sequence[str] = (),
    trusted: bool = False,
    srdf: str | Path | Srdf | None = None,
    **kwargs: Any,
) -> Robot:
    """Load an arm from URDF text (plain data, so a worker process can do it).

    Unless ``trusted``, meshes must resolve inside ``package_dirs`` (or
    example-robot-data's package), with the size limits of :func:`load_urdf`.

    Args:
        urdf_text: The URDF XML.
        tip: Tip frame name.
        package_dirs: Directories to resolve ``package://`` and relative mesh paths.
        trusted: Skip the path and size checks.
        srdf: The arm's SRDF, as for :func:`load_urdf`.
        **kwargs: Passed to :class:`~ftp.model.robot.Robot`.

    Raises:
        RobotError: If a mesh or the SRDF is refused or Pinocchio cannot
            parse the URDF.
    """
    place = _place(None, package_dirs)
    return _load_urdf_text(urdf_text, tip, place, trusted, _srdf_of(srdf, place, trusted), **kwargs)


def _load_urdf_text(
    urdf_text: str, tip: str, place: _Place, trusted: bool, srdf: Srdf | None, **kwargs: Any
) -> Robot:
    if not trusted:
        _check_meshes(urdf_text, place)
    model, collision, visual = _build_models(urdf_text, place.search_dirs, place.robot_file)
    pairs = _set_urdf_self_pairs(model, collision, urdf_text, srdf)
    kwargs.setdefault("name", model.name or "robot")
    kwargs["urdf_text"] = urdf_text
    kwargs.setdefault("visual_model", visual)
    return _with_origin(Robot(model, collision, tip, **kwargs), pairs)


def _with_origin(robot: Robot, pairs: SelfPairs) -> Robot:
    """``robot`` with where its self pairs came from recorded on its collision world."""
    robot.world.self_pairs_origin = pairs.origin
    return robot


class SrdfRefused(RobotError):
    """An SRDF that is missing, too large, outside the robot's place or not an SRDF."""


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
    place = _Place(str(path), tuple(Path(r).resolve() for r in place_roots), (), {})
    try:
        if trusted:
            _say_trusted(str(path), "read without path or size checks")
        else:
            _checked_file(place, "SRDF", str(path), path, MAX_SRDF_BYTES)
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


def _srdf_of(srdf: str | Path | Srdf | None, place: _Place, trusted: bool) -> Srdf | None:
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


def load_xacro(
    path: str | Path,
    tip: str,
    args: dict[str, str] | None = None,
    package_dirs: Sequence[str] = (),
    trusted: bool = False,
    srdf: str | Path | Srdf | None = None,
    **kwargs: Any,
) -> Robot:
    """Load an arm from a xacro file, expanded with xacrodoc (no ROS needed).

    Relative ``xacro:include`` file names resolve against the directory of
    ``path``, as ROS xacro resolves them. Unless ``trusted``, the expansion
    is safe (:func:`expand_xacro`) and the meshes of the result are checked
    as :func:`load_urdf` checks them.

    Args:
        path: The xacro file.
        tip: Tip frame name.
        args: Values of the file's ``<xacro:arg>`` directives.
        package_dirs: Package directories (``$(find pkg)``, ``package://``).
        trusted: Full xacro (Python expressions, any file), said on stderr.
        srdf: The arm's SRDF, as for :func:`load_urdf`.
        **kwargs: Passed to :class:`~ftp.model.robot.Robot`.

    Raises:
        RobotError: If the file is missing, xacro expansion fails or is
            refused, or a mesh is refused.
    """
    path = Path(path).resolve()
    if not path.is_file():
        raise RobotError(f"xacro file not found: {path}")
    text = expand_xacro(path, args, package_dirs, trusted)
    kwargs.setdefault("name", path.name.split(".")[0])
    place = _place(path, package_dirs)
    return _load_urdf_text(text, tip, place, trusted, _srdf_of(srdf, place, trusted), **kwargs)


@contextlib.contextmanager
def _working_directory(directory: Path) -> Iterator[None]:
    """Run a block in ``directory`` (xacrodoc resolves includes against it)."""
    saved = os.getcwd()
    os.chdir(directory)
    try:
        yield
    finally:
        os.chdir(saved)


def _compile_safely(text: str, subargs: dict[str, str], budget: Budget) -> Any:
    """The compile loop of xacrodoc (to a fixed point), with the size checked each pass."""
    import xacro

    dom = xacro.parse(text)
    before = dom.toxml()
    for _ in range(9):  # xacrodoc's max_runs = 10
        xacro.process_doc(dom, mappings=subargs)
        after = dom.toxml()
        if len(after) > MAX_URDF_BYTES:
            raise XacroRefused(f"the expanded URDF exceeds {MAX_URDF_BYTES} characters (budget)")
        if after == before:
            return dom
        before = after
        budget.check_time()
    raise XacroRefused("URDF file did not converge")


def expand_xacro(
    path: str | Path,
    args: dict[str, str] | None = None,
    package_dirs: Sequence[str] = (),
    trusted: bool = False,
) -> str:
    """Expand a xacro file to URDF text.

    Safe by default (:mod:`ftp.model.xacro_safe`): expressions go through a
    restricted evaluator, ``$(arg)`` and ``$(find pkg)`` of known packages
    only, includes inside the file's folder tree or a package directory, and
    the expansion runs within a budget. ``trusted`` expands with full
    xacrodoc (Python expressions, ``$(env)``, ``load_yaml``, any file) and
    says so on stderr.

    Args:
        path: The xacro file.
        args: Values of the file's ``<xacro:arg>`` directives.
        package_dirs: Package directories the file may use.
        trusted: Expand with full xacro.

    Raises:
        RobotError: If expansion fails or is refused (the message carries
            xacro's reason and names the file).
    """
    import xacro
    from xacrodoc import XacroDoc

    path = Path(path).resolve()
    place = _place(path, package_dirs)
    subargs = {str(k): str(v) for k, v in (args or {}).items()}

    def check_include(filename: str) -> None:
        _checked_file(place, "include", filename, Path(filename), MAX_ROBOT_FILE_BYTES)
        _refuse_doctype(_read_robot_file(Path(filename), place, "include"), filename)

    try:
        with xacro_lock, _working_directory(path.parent):
            xacro.init_stacks(None)  # no stale file stack from an earlier failed expansion
            if trusted:
                _say_trusted(str(path), "expanded with full xacro")
                doc = XacroDoc.from_file(str(path), subargs=subargs)
                return str(doc.to_urdf_string())
            text = _read_robot_file(path, place, "xacro file")
            _refuse_doctype(text, str(path))
            with restricted_xacro(place.packages, check_include) as budget:
                dom = _compile_safely(text, subargs, budget)
            _check_meshes(dom.toxml(), place)  # as written (the URDF is checked again)
            return str(XacroDoc(dom, rootdir=path.parent).to_urdf_string())
    except RobotError:  # a refused file: the message names the robot file and the file
        raise
    except Exception as exc:  # xacro and xacrodoc raise assorted types
        detail = " ".join(str(exc).split())
        if _refused(exc):
            detail += f" ({_TRUST_HINT})"
        raise RobotError(f"cannot expand xacro {path}: {detail}") from None


def _refused(exc: BaseException | None) -> bool:
    """Whether ``exc`` is, or wraps (xacro's ``exc`` attribute), a safe-mode refusal."""
    seen = 0
    while exc is not None and seen < 32:
        if isinstance(exc, XacroRefused):
            return True
        exc = getattr(exc, "exc", None)
        seen += 1
    return False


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
) -> str:
    """Replace the pairs of ``collision`` by an example-robot-data arm's self pairs.

    With ``srdf`` (the task's own), :func:`~ftp.model.self_collision.srdf_pairs`.
    Else every pair of geometries on different joints
    (``GeometryModel.addAllCollisionPairs``), minus the pairs the package's
    SRDF (``srdf_path``, a trusted file of the installed package) disables
    (adjacent links, pairs that never touch); without one the arm gets no
    self pairs.

    Returns:
        Where the pairs came from (:attr:`~ftp.model.collision.CollisionWorld.self_pairs_origin`).
    """
    if srdf is not None:
        pairs = srdf_pairs(model, collision, srdf)
        apply_pairs(collision, pair_indices(collision, pairs))
        return pairs.origin
    collision.removeAllCollisionPairs()
    if srdf_path is None:
        return "none (example-robot-data has no SRDF for it)"
    collision.addAllCollisionPairs()
    pin.removeCollisionPairs(model, collision, srdf_path, False)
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


def load_example_robot(name: str, tip: str, srdf: Srdf | None = None, **kwargs: Any) -> Robot:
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
        srdf: An SRDF to use instead of the package's (:func:`read_srdf`).
        **kwargs: Passed to :class:`~ftp.model.robot.Robot`.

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
    origin = _set_self_collision_pairs(model, collision, loaded.srdf_path, srdf)
    reference = np.array(
        [
            loaded.reference[loaded.model.joints[loaded.model.getJointId(j)].idx_q]
            for j in list(model.names)[1:]
        ]
    )
    kwargs.setdefault("name", name)
    kwargs.setdefault("visual_model", visual)
    kwargs.setdefault("reference_posture", reference)
    robot = Robot(model, collision, tip, **kwargs)
    robot.world.self_pairs_origin = origin
    return robot


class RobotSource(Protocol):
    """Where a task's robot comes from (:class:`ftp.task.RobotSpec`).

    Attributes:
        source: ``"urdf"``, ``"xacro"`` or ``"model"``.
        location: Absolute file path, or the example-robot-data name.
        tip: Tip frame name.
        trusted: Load the robot file with full xacro and no path or size
            checks.
        package_dirs: Absolute package directories the robot file may use.
        srdf: Absolute path of the arm's SRDF (``[robot] srdf``), or ``None``.
        args: Values of a xacro file's ``<xacro:arg>`` directives, as
            ``(name, text)`` pairs.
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

    @property
    def trusted(self) -> bool:
        """Load the robot file with full xacro and no path or size checks."""
        ...

    @property
    def package_dirs(self) -> Sequence[str]:
        """Absolute package directories the robot file may use."""
        ...

    @property
    def srdf(self) -> str | None:
        """Absolute path of the arm's SRDF, or ``None``."""
        ...

    @property
    def args(self) -> Sequence[tuple[str, str]]:
        """Values of a xacro file's ``<xacro:arg>`` directives, as ``(name, text)`` pairs."""
        ...


def robot_text(spec: RobotSource) -> str | None:
    """A task's robot as URDF text (a xacro file expanded), or ``None`` for a model.

    What a worker process on another machine needs instead of the robot
    file (:func:`load_robot`'s ``urdf_text``); its meshes are still files.

    Raises:
        RobotError: If the file cannot be read or expanded (as when loading it).
    """
    if spec.source == "model":
        return None
    dirs, trusted = tuple(spec.package_dirs), spec.trusted
    path = Path(spec.location)
    if spec.source == "xacro":
        return expand_xacro(path, dict(spec.args) or None, dirs, trusted)
    if trusted:
        return path.read_text()
    return _read_robot_file(path, _place(path, dirs), "URDF file")


def load_robot(
    spec: RobotSource,
    file: str | None = None,
    urdf_text: str | None = None,
    **robot_kwargs: Any,
) -> Robot:
    """Load a task's robot and check that it is redundant for its task space.

    Args:
        spec: The task's ``[robot]`` table (source, location, tip, trust,
            package directories).
        file: The task file, for messages.
        urdf_text: The robot file as URDF text (:func:`robot_text`, made
            elsewhere), loaded instead of the file; relative mesh paths
            resolve against the robot file's folder and the package
            directories. Ignored for an example-robot-data model.
        **robot_kwargs: Passed to :class:`~ftp.model.robot.Robot` (task space, tool
            orientation, limits, obstacles, clearance).

    Raises:
        TaskFileError: If the robot cannot be loaded (wraps the cause; the
            field is ``robot.tip``, ``limits.lower``/``limits.upper`` or
            ``robot.<source>``), or has no more joints than task dimensions
            (``task.space``).
    """
    dirs, trusted = tuple(spec.package_dirs), spec.trusted
    srdf = None
    if spec.srdf is not None:
        robot_file = None if spec.source == "model" else Path(spec.location)
        try:  # where the robot file's meshes may be: its folder tree, the package dirs
            srdf = read_srdf(spec.srdf, _place(robot_file, dirs).roots, trusted)
        except SrdfRefused as exc:
            raise TaskFileError(file, "robot.srdf", str(exc)) from None
    try:
        if urdf_text is not None and spec.source != "model":
            folders = (str(Path(spec.location).parent), *dirs)
            robot = load_urdf_string(urdf_text, spec.tip, folders, trusted, srdf, **robot_kwargs)
        elif spec.source == "urdf":
            robot = load_urdf(spec.location, spec.tip, dirs, trusted, srdf, **robot_kwargs)
        elif spec.source == "xacro":
            args = dict(spec.args) or None
            robot = load_xacro(spec.location, spec.tip, args, dirs, trusted, srdf, **robot_kwargs)
        else:
            robot = load_example_robot(spec.location, spec.tip, srdf, **robot_kwargs)
    except FrameNotFound as exc:
        raise TaskFileError(file, "robot.tip", f"unknown frame {exc.frame!r}", exc.frames) from None
    except ShapeError as exc:
        if exc.name.startswith("limits."):  # the field is named once, in brackets
            reason = f"must have shape {exc.expected} (one per joint), got {exc.got}"
            raise TaskFileError(file, exc.name, reason) from None
        raise TaskFileError(file, f"robot.{spec.source}", str(exc)) from None
    except FtpError as exc:
        raise TaskFileError(file, f"robot.{spec.source}", str(exc)) from None
    if robot.m >= robot.n:
        raise TaskFileError(
            file,
            "task.space",
            f"space {robot.space.name!r} has dimension {robot.m} but the arm has "
            f"only {robot.n} joints: it needs at least {robot.m + 1} for "
            f"redundancy; {redundancy_hint(robot.n)}",
        )
    return robot
