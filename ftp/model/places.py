"""Where a robot file may reach, and the checks on every file it names.

A robot file is untrusted by default: the files it includes and the meshes
it names must lie in its folder tree or a known package directory
(:class:`Place`), within the size limits below, and no DTD is expanded.
``trusted`` (``[robot] trusted = true``, ``--trust-robot-files``) lifts this,
and the loaders say so on standard error (:func:`say_trusted`).
"""

from __future__ import annotations

import contextlib
import functools
import os
import re
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree

from ..exceptions import RobotError

__all__ = [
    "MAX_MESH_BYTES",
    "MAX_MESH_TOTAL_BYTES",
    "MAX_ROBOT_FILE_BYTES",
    "MAX_URDF_BYTES",
    "TRUST_HINT",
    "Place",
    "check_meshes",
    "checked_file",
    "example_robot_data_package",
    "read_robot_file",
    "refuse_doctype",
    "robot_place",
    "say_trusted",
]

MAX_ROBOT_FILE_BYTES = 10 << 20  # a URDF or xacro file, and each file it includes


MAX_URDF_BYTES = 20 << 20  # the URDF a xacro file expands to (characters)


MAX_MESH_BYTES = 20 << 20  # each mesh file a URDF refers to


MAX_MESH_TOTAL_BYTES = 64 << 20  # all mesh references of one URDF together


TRUST_HINT = (
    "refused in safe mode; for your own files set [robot] trusted = true "
    "or pass --trust-robot-files"
)


@dataclass(frozen=True)
class Place:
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
        """The roots, for messages."""
        return ", ".join(str(r) for r in self.roots) or "none"


@functools.lru_cache(maxsize=1)
def example_robot_data_package() -> Path | None:
    """The ``example-robot-data`` package directory (``package://example-robot-data/...``)."""
    try:
        from example_robot_data.robots_loader import getModelPath

        return Path(getModelPath("panda_description/urdf/panda.urdf")).resolve().parent
    except Exception:  # pragma: no cover - example-robot-data is a dependency
        return None


def robot_place(robot_file: Path | None, package_dirs: Sequence[str | Path]) -> Place:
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
    erd = example_robot_data_package()
    if erd is not None:
        roots.append(erd)
        search.append(str(erd.parent))
        packages.setdefault(erd.name, str(erd))
    name = str(robot_file) if robot_file is not None else "<urdf text>"
    return Place(name, tuple(roots), tuple(search), packages)


def checked_file(place: Place, what: str, reference: str, path: Path, limit: int) -> int:
    """The size of ``path`` after checking it lies inside ``place`` and is small enough."""
    try:
        real = path.resolve(strict=True)
    except (OSError, RuntimeError):
        raise RobotError(f"{place.robot_file}: {what} {reference!r} not found ({path})") from None
    if not place.inside(real):
        raise RobotError(
            f"{place.robot_file}: {what} {reference!r} resolves to {real}, outside the robot's "
            f"folder and the known package directories ({place.where()}); {TRUST_HINT}"
        )
    if not real.is_file():
        raise RobotError(f"{place.robot_file}: {what} {reference!r} is not a regular file ({real})")
    size = real.stat().st_size
    if size > limit:
        raise RobotError(
            f"{place.robot_file}: {what} {reference!r} is {size / 2**20:.1f} MB, more than the "
            f"{limit / 2**20:g} MB allowed ({real}); {TRUST_HINT}"
        )
    return size


def _local(name: str) -> str:
    """An XML tag or attribute name without its ``{namespace}``."""
    return name.rpartition("}")[2]


_DOCTYPE = re.compile(r"<!\s*(DOCTYPE|ENTITY)", re.IGNORECASE)


def refuse_doctype(text: str, where: str) -> None:
    """Refuse DTDs: entities expand (a small file, gigabytes of text); robots need none."""
    if _DOCTYPE.search(text):
        raise RobotError(
            f"{where}: a DOCTYPE or ENTITY declaration (entities are not expanded in safe "
            f"mode; robot files need none); {TRUST_HINT}"
        )


def read_robot_file(path: Path, place: Place, what: str) -> str:
    """The text of a robot file, refused when it is larger than :data:`MAX_ROBOT_FILE_BYTES`."""
    checked_file(place, what, str(path), path, MAX_ROBOT_FILE_BYTES)
    try:
        with path.open("rb") as fh:
            data = fh.read(MAX_ROBOT_FILE_BYTES + 1)
        return data.decode().replace("\r\n", "\n").replace("\r", "\n")  # as read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise RobotError(f"cannot read {what} {path}: {exc}") from None


def _mesh_path(reference: str, place: Place) -> Path | None:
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


def check_meshes(urdf_text: str, place: Place) -> None:
    """Refuse mesh (and texture) files outside ``place``, too large, or too many bytes in all.

    Raises:
        RobotError: Naming the robot file and the offending file name.
    """
    if len(urdf_text) > MAX_URDF_BYTES:
        raise RobotError(
            f"{place.robot_file}: the URDF has {len(urdf_text)} characters, more than "
            f"{MAX_URDF_BYTES} allowed; {TRUST_HINT}"
        )
    refuse_doctype(urdf_text, place.robot_file)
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
        total += checked_file(place, tag, reference, path, MAX_MESH_BYTES)
        if total > MAX_MESH_TOTAL_BYTES:
            raise RobotError(
                f"{place.robot_file}: its meshes add up to more than "
                f"{MAX_MESH_TOTAL_BYTES / 2**20:g} MB (at {reference!r}); {TRUST_HINT}"
            )


def say_trusted(robot_file: str, how: str) -> None:
    """Say on standard error that a robot file was read as trusted, and how."""
    print(f"ftp: robot file {robot_file} {how} (trusted)", file=sys.stderr, flush=True)
