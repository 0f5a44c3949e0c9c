"""Writing a plan's result files into a directory as one set.

:func:`save_plan` writes the files of :func:`ftp.results.plan_files` with
:func:`write_plan_files`: under :func:`ftp.io.dir_lock`, it removes
``verify.json`` and then ``manifest.json`` before it moves any new file in,
and moves the new manifest in last; a reader that finds a manifest therefore
finds the files it describes (or a digest that does not match).
"""

from __future__ import annotations

from pathlib import Path

from ..io import dir_lock, write_files
from ..planner import Plan
from .document import PLAN_FILES, plan_files
from .manifest import MANIFEST, listed_files
from .verification import VERIFY_FILES

__all__ = ["save_plan", "write_plan_files"]


def write_plan_files(files: dict[str, bytes], out_dir: str | Path) -> list[Path]:
    """Write the files of a plan (:func:`ftp.results.plan_files`) into ``out_dir`` as one set.

    The verification files of an earlier plan and its files this set does not
    hold are removed before the first new file is moved in; the files are
    moved in in their order (``manifest.json`` last).

    Returns:
        The files written.

    Raises:
        ResultBusy: If another process is writing ``out_dir``.
    """
    with dir_lock(out_dir) as out:
        earlier = listed_files(out)
        stale = [
            name
            for name in (*VERIFY_FILES[1:], *PLAN_FILES, *earlier)
            if name not in files and name != MANIFEST
        ]
        # the certificate first, then the index: no reader sees either beside new files
        return write_files(out, files, remove=["verify.json", MANIFEST, *stale])


def save_plan(plan: Plan, out_dir: str | Path, figures: bool = True) -> list[Path]:
    """Write the plan's result files into ``out_dir`` as one set.

    Files: ``trajectory.csv`` (when one was found), ``summary.json``,
    ``plan.npz``, ``task.json``, ``robot.urdf``, the PNG figures and, last,
    ``manifest.json`` with the digest of each (:func:`ftp.results.plan_files`).
    The verification files of an earlier plan and its files this plan does
    not write are removed before the first new file is moved in.

    Returns:
        The files written.

    Raises:
        ResultBusy: If another process is writing ``out_dir``.
    """
    return write_plan_files(plan_files(plan, figures=figures), out_dir)
