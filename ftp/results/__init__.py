"""Plan results on disk: trajectory CSV, summary JSON, sets NPZ, figures and manifest.

A result directory describes itself: ``task.json`` is the task as planned
(steps and settings filled in, robot file paths made absolute) and
``robot.urdf`` the exact URDF the planner loaded. ``ftp verify DIR`` rebuilds
the robot from the task's own robot file (so meshes next to it still
resolve) and refuses to go on if that file no longer expands to
``robot.urdf``.

The directory is written as a set, indexed by ``manifest.json`` (every file's
SHA-256 and size, moved in last); a reader checks the files against it, and
``verify.json`` records the digests of the manifest and trajectory it
verified. Writers hold :func:`ftp.io.dir_lock`. Every file is read as data
that may be hostile: opened relative to the directory, never through a
link, a regular file, each read bounded and checked against its digest
before it is parsed.

The modules:

* :mod:`~ftp.results.document`: what a plan is as files (:func:`plan_files`,
  pure: name -> bytes, ``manifest.json`` last; :func:`task_document`,
  :func:`plan_arrays`).
* :mod:`~ftp.results.names`: the fixed set of names a result directory holds.
* :mod:`~ftp.results.manifest`: ``manifest.json`` made, read and checked.
* :mod:`~ftp.results.write`: :func:`save_plan`, :func:`write_plan_files`,
  :func:`check_result_dir` (a writer replaces only what ftp wrote).
* :mod:`~ftp.results.read`: :func:`load_saved_plan`, :class:`SavedPlan`,
  :func:`load_plan_arrays`.
* :mod:`~ftp.results.trajectory`: ``trajectory.csv`` read back, checked.
* :mod:`~ftp.results.summary`: ``summary.json``'s fields, each of its type.
* :mod:`~ftp.results.verification`: ``verify.json`` and its figures.
* :mod:`~ftp.results.limits`: the size limits of result files.
"""

from __future__ import annotations

from .document import plan_arrays, plan_files, task_document
from .limits import (
    MANIFEST_MAX_BYTES,
    MAX_JOINT_NAME_CHARS,
    MAX_TASK_SPACE_COLUMNS,
    SUMMARY_MAX_BYTES,
    TASK_MAX_BYTES,
    URDF_MAX_BYTES,
    VERIFY_MAX_BYTES,
)
from .manifest import MANIFEST_FORMAT, manifest_bytes
from .names import LISTED_NAMES, MANIFEST, PLAN_FIGURES, PLAN_FILES, RESULT_NAMES, VERIFY_FILES
from .read import Prediction, SavedPlan, load_plan_arrays, load_saved_plan
from .trajectory import TIME_TOLERANCE_S
from .verification import load_verification, save_verification
from .write import check_result_dir, save_plan, write_plan_files

__all__ = [
    "LISTED_NAMES",
    "MANIFEST",
    "MANIFEST_FORMAT",
    "MANIFEST_MAX_BYTES",
    "MAX_JOINT_NAME_CHARS",
    "MAX_TASK_SPACE_COLUMNS",
    "PLAN_FIGURES",
    "PLAN_FILES",
    "RESULT_NAMES",
    "SUMMARY_MAX_BYTES",
    "TASK_MAX_BYTES",
    "TIME_TOLERANCE_S",
    "URDF_MAX_BYTES",
    "VERIFY_FILES",
    "VERIFY_MAX_BYTES",
    "Prediction",
    "SavedPlan",
    "task_document",
    "plan_arrays",
    "plan_files",
    "check_result_dir",
    "save_plan",
    "write_plan_files",
    "load_plan_arrays",
    "load_saved_plan",
    "manifest_bytes",
    "save_verification",
    "load_verification",
]
