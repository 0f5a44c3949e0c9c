"""The fixed set of file names a result directory holds: nothing else is read, listed or replaced.

A result directory may come from anyone, and so may its ``manifest.json``:
the names it lists are taken from this set only (no ``..``, no path, no
name of a file ftp never writes), and a writer removes or replaces only
names of this set that its own index files list.
"""

from __future__ import annotations

__all__ = [
    "MANIFEST",
    "PLAN_FILES",
    "PLAN_FIGURES",
    "LISTED_NAMES",
    "VERIFY_FILES",
    "RESULT_NAMES",
]

#: The index of a result directory (see :mod:`ftp.results.manifest`).
MANIFEST = "manifest.json"

#: The figures :func:`ftp.viz.figures.plan_figures` may make.
PLAN_FIGURES = (
    "preimage_mesh.png",
    "set_sizes.png",
    "tolerant_sets.png",
    "acceptable_set.png",
    "graph.png",
    "joints.png",
    "best_effort.png",
)

#: Files of an earlier plan that :func:`ftp.results.save_plan` removes when it does not
#: write them (and those the earlier ``manifest.json`` lists).
PLAN_FILES = (
    "trajectory.csv",
    "plan.npz",
    "task.json",
    "robot.urdf",
    "robot.srdf",
    "summary.json",
    "best_effort.png",
)

#: The names a ``manifest.json`` may list: a plan's files and figures.
LISTED_NAMES = frozenset(PLAN_FILES) | frozenset(PLAN_FIGURES)

#: The verification files (``verify.json`` first, its index).
VERIFY_FILES = (
    "verify.json",
    "verify_errors.png",
    "verify_tolerated.png",
    "failure_joints.png",
    "failure_velocities.png",
    "failure_error.png",
)

#: Every name ftp writes into a result directory.
RESULT_NAMES = LISTED_NAMES | frozenset(VERIFY_FILES) | {MANIFEST}
