"""The resume store: which points of a study are done, by a content hash.

A point is done when ``DIR/<id>/point.json`` exists and holds the point's
key: the SHA-256 of its task document (:func:`ftp.results.task_document`:
robot file named absolutely, every setting filled in), of its robot as URDF
text (a xacro file expanded with its includes and arguments) and of the
planner version (:data:`PLANNER_VERSION`). ``point.json`` is
written last, in the same atomic set as the point's result files
(:func:`ftp.io.write_files`), so a point whose files are not all there is not
done, and a changed task, robot or planner is planned again.
"""

from __future__ import annotations

import json
from importlib.metadata import version
from pathlib import Path
from typing import Any

from ..io import LOCK_NAME, dir_lock, json_bytes, sha256_hex, write_files
from ..task import Task
from .point import PointOutcome, PointRow

__all__ = ["PLANNER_VERSION", "POINT_FILE", "PointStore", "point_key"]

#: Part of every point's key: bump the suffix when the planner's results change
#: without a version change, so that old points are planned again.
PLANNER_VERSION = f"ftp {version('ftp')} / study 1"
#: A point's completion record, written last into its directory.
POINT_FILE = "point.json"


def point_key(task: Task, urdf_text: str | None) -> str:
    """The content hash of a point: task document, robot as URDF text, planner version.

    Args:
        task: The point's task.
        urdf_text: Its robot as URDF text (:func:`ftp.model.loaders.robot_text`:
            a xacro file's includes and arguments expanded), or ``None`` for
            an example-robot-data model (named by the task document).
    """
    from ..results import task_document

    robot_digest = None if urdf_text is None else sha256_hex(urdf_text.encode())
    text = json.dumps(
        {"task": task_document(task), "robot": robot_digest, "planner": PLANNER_VERSION},
        sort_keys=True,
        default=str,
    )
    return sha256_hex(text.encode())


class PointStore:
    """The point directories of a study's result directory.

    Args:
        out: The study's result directory (``DIR``).
    """

    def __init__(self, out: str | Path) -> None:
        self.out = Path(out)

    def done(self, point_id: str, key: str) -> PointRow | None:
        """The row recorded for ``point_id`` if it was planned with ``key``, else ``None``."""
        path = self.out / point_id / POINT_FILE
        try:
            record = json.loads(path.read_text())
            if not isinstance(record, dict) or record.get("key") != key:
                return None
            return PointRow.from_record(record["row"])
        except (OSError, ValueError, KeyError, TypeError):  # not done: planned again
            return None

    def record(
        self, point_id: str, key: str, values: dict[str, Any], outcome: PointOutcome
    ) -> None:
        """Write the point's files, then its completion record, as one atomic set.

        Files of an earlier run of this point that the new set does not
        hold are removed first (the old record first of all).
        """
        directory = self.out / point_id
        with dir_lock(directory):
            old = sorted(
                p.name
                for p in directory.iterdir()
                if p.is_file() and p.name != LOCK_NAME and p.name not in outcome.files
            )
            record = {"key": key, "planner": PLANNER_VERSION, "values": values}
            record["row"] = outcome.row.record()
            files = {**outcome.files, POINT_FILE: json_bytes(record)}
            write_files(directory, files, remove=[POINT_FILE, "manifest.json", *old])
