"""A trajectory as a file a robot stack reads: ``ftp export``'s formats.

``json`` and ``yaml`` hold a ROS 2 ``trajectory_msgs/msg/JointTrajectory``:
``joint_names`` and ``points``, each with ``positions`` [rad], ``velocities``
[rad/s], ``accelerations`` (empty: the trajectories have none to give, see
:mod:`ftp.execution.dense`) and ``time_from_start`` as ``sec`` and
``nanosec``. ``csv`` has one row per sample: the time [s], the positions, the
velocities, the columns named after the joints.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..exceptions import FtpError
from ..io import csv_bytes, json_bytes

__all__ = ["EXPORT_FORMATS", "export_bytes", "joint_trajectory", "time_from_start"]

#: The formats of ``ftp export --format``.
EXPORT_FORMATS = ("json", "csv", "yaml")


def time_from_start(t: float) -> dict[str, int]:
    """``builtin_interfaces/msg/Duration`` of ``t`` [s]: whole seconds and nanoseconds."""
    nanoseconds = int(round(t * 1e9))
    return {"sec": nanoseconds // 1_000_000_000, "nanosec": nanoseconds % 1_000_000_000}


def joint_trajectory(
    joint_names: Sequence[str], times: np.ndarray, positions: np.ndarray, velocities: np.ndarray
) -> dict[str, Any]:
    """A ``JointTrajectory`` message as plain data (JSON- and YAML-ready)."""
    return {
        "joint_names": list(joint_names),
        "points": [
            {
                "positions": [float(x) for x in q],
                "velocities": [float(x) for x in v],
                "accelerations": [],
                "time_from_start": time_from_start(float(t)),
            }
            for t, q, v in zip(times, positions, velocities, strict=True)
        ],
    }


def _yaml(message: dict[str, Any]) -> bytes:
    """The message in block YAML (what ``ros2 topic pub`` and ``ros2 action send_goal`` read)."""

    def numbers(values: Sequence[float]) -> str:
        return "[" + ", ".join(repr(float(x)) for x in values) + "]"

    lines = ["joint_names: [" + ", ".join(_quoted(n) for n in message["joint_names"]) + "]"]
    lines.append("points:")
    for point in message["points"]:
        stamp = point["time_from_start"]
        lines.append(f"  - positions: {numbers(point['positions'])}")
        lines.append(f"    velocities: {numbers(point['velocities'])}")
        lines.append("    accelerations: []")
        lines.append(f"    time_from_start: {{sec: {stamp['sec']}, nanosec: {stamp['nanosec']}}}")
    return ("\n".join(lines) + "\n").encode()


def _quoted(text: str) -> str:
    """A YAML double-quoted scalar (JSON's string escapes are YAML's)."""
    return json.dumps(text)


def export_bytes(
    kind: str,
    joint_names: Sequence[str],
    times: np.ndarray,
    positions: np.ndarray,
    velocities: np.ndarray,
) -> bytes:
    """The file of format ``kind`` (one of :data:`EXPORT_FORMATS`).

    Raises:
        FtpError: If the format is unknown or a value is not finite.
    """
    if kind not in EXPORT_FORMATS:
        raise FtpError(f"unknown export format {kind!r} (valid: {', '.join(EXPORT_FORMATS)})")
    if not (np.all(np.isfinite(positions)) and np.all(np.isfinite(velocities))):
        raise FtpError("the trajectory to export has values that are not finite")
    if kind == "csv":
        header = ["time_s", *[f"{n}_rad" for n in joint_names]]
        header += [f"{n}_rad_s" for n in joint_names]
        return csv_bytes(header, np.column_stack([times, positions, velocities]))
    message = joint_trajectory(joint_names, times, positions, velocities)
    if kind == "json":
        return json_bytes(message)
    return _yaml(message)
