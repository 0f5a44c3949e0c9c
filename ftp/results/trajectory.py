"""``trajectory.csv`` read back: the file a controller runs, checked cell by cell.

The header must be ``t,<joint names>`` in the robot's order, every row
``1 + n`` finite numbers, and the times the plan's step times; every refusal
is a :class:`~ftp.exceptions.ResultFileError` naming the line and column,
quoting at most a short, escaped excerpt (:func:`ftp.tables.shown`) of the
file, which has passed its digest before it is parsed.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..exceptions import ResultFileError
from ..tables import shown

__all__ = ["TIME_TOLERANCE_S", "TrajectoryTable", "parse_trajectory"]

TIME_TOLERANCE_S = 1e-9  # trajectory.csv times against the plan's step times


class TrajectoryTable(NamedTuple):
    """The rows of a ``trajectory.csv``.

    Attributes:
        times: Step times (P,) [s].
        joint_values: Joint positions (P, n) [rad], in the robot's joint order.
    """

    times: np.ndarray
    joint_values: np.ndarray


def parse_trajectory(
    path: Path, data: bytes, joint_names: Sequence[str], times: np.ndarray
) -> TrajectoryTable:
    """Times (P,) and joint values (P, n) of ``trajectory.csv``, validated.

    Args:
        path: The file, for the messages.
        data: Its bytes (read bounded already).
        joint_names: The robot's joint names, in order.
        times: The plan's step times (P,) [s].

    Raises:
        ResultFileError: If it is not UTF-8 CSV, its header is not the
            robot's joints, a row is malformed, or its times are not the plan's.
    """
    expected = ["t", *joint_names]
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ResultFileError(path, f"not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    try:
        rows = list(csv.reader(io.StringIO(text, newline="")))
    except csv.Error as exc:
        raise ResultFileError(path, f"not CSV: {exc}") from None
    if not rows:
        raise ResultFileError(path, "empty (valid header: " + ",".join(expected) + ")")
    if rows[0] != expected:
        raise ResultFileError(
            path,
            f"header {shown(','.join(rows[0]))} does not match the robot's joints",
            [",".join(expected)],
        )
    body = rows[1:]
    if len(body) != len(times):
        raise ResultFileError(path, f"{len(body)} rows, the plan has {len(times)} steps")
    values = np.empty((len(body), len(expected)))
    for r, row in enumerate(body):
        line = r + 2
        if len(row) != len(expected):
            raise ResultFileError(
                path, f"line {line}: {len(row)} columns, expected {len(expected)}"
            )
        for c, cell in enumerate(row):
            try:
                x = float(cell)
            except ValueError:
                raise ResultFileError(
                    path, f"line {line}, column {expected[c]}: {shown(cell)} is not a number"
                ) from None
            if not math.isfinite(x):
                raise ResultFileError(
                    path, f"line {line}, column {expected[c]}: {shown(cell)} is not finite"
                )
            values[r, c] = x
    t = values[:, 0]
    back = np.flatnonzero(np.diff(t) <= 0)
    if back.size:
        raise ResultFileError(
            path, f"line {int(back[0]) + 3}, column t: times must increase strictly"
        )
    off = np.flatnonzero(np.abs(t - times) > TIME_TOLERANCE_S)
    if off.size:
        k = int(off[0])
        raise ResultFileError(
            path,
            f"line {k + 2}, column t: {float(t[k])!r} s is not the plan's step time "
            f"{float(times[k])!r} s",
        )
    return TrajectoryTable(t, values[:, 1:])
