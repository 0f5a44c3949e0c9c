"""Xacro files expanded to URDF text: safely by default, with full xacro when trusted.

The safe expansion (:mod:`ftp.model.xacro_safe`) runs no Python, reads no
environment, includes files only inside the robot's place
(:mod:`ftp.model.places`) and stays within a budget. Relative includes
resolve against the including file's directory, as ROS xacro resolves them;
the process's working directory is never changed.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..exceptions import RobotError
from .places import (
    MAX_ROBOT_FILE_BYTES,
    MAX_URDF_BYTES,
    TRUST_HINT,
    check_meshes,
    checked_file,
    read_robot_file,
    refuse_doctype,
    robot_place,
    say_trusted,
)
from .xacro_safe import ExpansionBudget, XacroRefused, restricted_xacro, xacro_lock

__all__ = ["expand_xacro", "refused"]


def _compile_safely(text: str, subargs: dict[str, str], budget: ExpansionBudget) -> Any:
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
    place = robot_place(path, package_dirs)
    subargs = {str(k): str(v) for k, v in (args or {}).items()}

    def check_include(filename: str) -> None:
        checked_file(place, "include", filename, Path(filename), MAX_ROBOT_FILE_BYTES)
        refuse_doctype(read_robot_file(Path(filename), place, "include"), filename)

    try:
        with xacro_lock:
            # The file stack starts at the file itself: relative includes resolve
            # against the including file's directory (no change of working directory),
            # and no stale stack is left from an earlier failed expansion.
            xacro.init_stacks(str(path))
            if trusted:
                say_trusted(str(path), "expanded with full xacro")
                doc = XacroDoc.from_file(str(path), subargs=subargs)
                return str(doc.to_urdf_string())
            text = read_robot_file(path, place, "xacro file")
            refuse_doctype(text, str(path))
            with restricted_xacro(place.packages, check_include) as budget:
                dom = _compile_safely(text, subargs, budget)
            check_meshes(dom.toxml(), place)  # as written (the URDF is checked again)
            return str(XacroDoc(dom, rootdir=path.parent).to_urdf_string())
    except RobotError:  # a refused file: the message names the robot file and the file
        raise
    except Exception as exc:  # xacro and xacrodoc raise assorted types
        detail = " ".join(str(exc).split())
        if refused(exc):
            detail += f" ({TRUST_HINT})"
        raise RobotError(f"cannot expand xacro {path}: {detail}") from None


def refused(exc: BaseException | None) -> bool:
    """Whether ``exc`` is, or wraps (xacro's ``exc`` attribute), a safe-mode refusal."""
    seen = 0
    while exc is not None and seen < 32:
        if isinstance(exc, XacroRefused):
            return True
        exc = getattr(exc, "exc", None)
        seen += 1
    return False
