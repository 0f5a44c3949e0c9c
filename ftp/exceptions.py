"""One exception family for everything ``ftp`` refuses.

Every error a user can cause (a malformed task file, an unknown frame, a path
the arm cannot reach, arrays of the wrong shape) is an :class:`FtpError`. The
subclasses keep the offending field and, where there is a closed set of valid
answers, the valid choices, so that a caller can print one clear line.
Errors from Pinocchio, coal or the TOML parser are caught and re-raised as
members of this family, so that no backend exception leaks to the user.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

__all__ = [
    "FtpError",
    "TaskFileError",
    "RobotError",
    "FrameNotFound",
    "SrdfRefused",
    "UnreachablePath",
    "ShapeError",
    "InvalidSetting",
    "ResultFileError",
    "ResultBusy",
    "BudgetExceeded",
    "one_line",
]


def one_line(text: str) -> str:
    """A message as one line (its whitespace runs collapsed), for a table cell."""
    return " ".join(text.split())


class FtpError(Exception):
    """Root of every error raised by ``ftp``."""


def _choices_text(choices: Iterable[str] | None) -> str:
    if not choices:
        return ""
    return " (valid: " + ", ".join(str(c) for c in choices) + ")"


class TaskFileError(FtpError):
    """A task file is malformed: missing key, wrong type or shape, bad value.

    Attributes:
        file: Path of the task file, or ``None`` for a task built in memory.
        field: Dotted name of the offending key, e.g. ``"path.points"``.
        reason: What is wrong with it.
        choices: The valid values, when they form a closed set.
    """

    def __init__(
        self,
        file: str | Path | None,
        field: str,
        reason: str,
        choices: Iterable[str] | None = None,
    ) -> None:
        self.file = None if file is None else str(file)
        self.field = field
        self.reason = reason
        self.choices = list(choices) if choices is not None else None
        where = f"{self.file}: " if self.file else ""
        super().__init__(f"{where}[{field}] {reason}{_choices_text(self.choices)}")


class RobotError(FtpError):
    """A robot description cannot be loaded or is not supported."""


class FrameNotFound(RobotError):
    """A frame name that the robot model does not have.

    Attributes:
        frame: The name asked for.
        frames: The frame names the model has.
    """

    def __init__(self, frame: str, frames: Iterable[str]) -> None:
        self.frame = frame
        self.frames = list(frames)
        super().__init__(f"unknown frame {frame!r}{_choices_text(self.frames)}")


class SrdfRefused(RobotError):
    """An SRDF that is missing, too large, outside the robot's place or not an SRDF."""


class UnreachablePath(TaskFileError):
    """A point of the Cartesian path lies outside the arm's workspace.

    Attributes:
        time: Path time of the first unreachable point [s].
        point: That point, in task coordinates.
    """

    def __init__(self, file: str | Path | None, time: float, point: Iterable[float]) -> None:
        self.time = float(time)
        self.point = [float(x) for x in point]
        pretty = ", ".join(f"{x:.4g}" for x in self.point)
        super().__init__(
            file,
            "path",
            f"point ({pretty}) at t = {self.time:.3f} s is outside the workspace "
            "of the arm (no posture reaches it)",
        )


class ShapeError(FtpError):
    """An array passed to the API has the wrong shape.

    Attributes:
        name: Name of the argument.
        expected: The expected shape, as text such as ``"(N, 3)"``.
        got: The shape received.
    """

    def __init__(self, name: str, expected: str, got: tuple[int, ...]) -> None:
        self.name = name
        self.expected = expected
        self.got = tuple(got)
        super().__init__(f"{name} must have shape {expected}, got {self.got}")


class InvalidSetting(FtpError):
    """A planner or controller setting is out of its range (or not finite).

    Raised on construction of :class:`~ftp.PlannerSettings` and
    :class:`~ftp.ControllerSettings`, so that Python callers get the checks a
    task file gets.

    Attributes:
        name: The setting, e.g. ``"spacing_deg"``.
        value: The value given.
        reason: What is wrong with it, e.g. ``"must be positive and finite"``.
    """

    def __init__(self, name: str, value: object, reason: str) -> None:
        self.name = name
        self.value = value
        self.reason = reason
        super().__init__(f"{name} {reason}, got {value!r}")


class ResultFileError(FtpError):
    """A file of a result directory is missing, malformed or changed since planning.

    Attributes:
        file: Path of the offending file.
        reason: What is wrong with it (the row and column, where there is one).
        choices: The valid values, when they form a closed set.
    """

    def __init__(self, file: str | Path, reason: str, choices: Iterable[str] | None = None) -> None:
        self.file = str(file)
        self.reason = reason
        self.choices = list(choices) if choices is not None else None
        super().__init__(f"{self.file}: {reason}{_choices_text(self.choices)}")


class ResultBusy(FtpError):
    """Another process holds the lock of a result directory.

    Attributes:
        directory: The result directory.
        pid: The process holding the lock, or ``None`` when it is not known.
    """

    def __init__(self, directory: str | Path, pid: int | None) -> None:
        self.directory = str(directory)
        self.pid = pid
        who = f" (pid {pid})" if pid is not None else ""
        super().__init__(f"{self.directory} is being written by another ftp process{who}")


class BudgetExceeded(FtpError):
    """A problem's estimated size is over its budget (:mod:`ftp.planner.budget`).

    Attributes:
        where: The task file or name.
        need: What the problem needs and which budget that is over, as text.
        fields: The values the estimate was computed from, as text.
        estimate: The estimate (:class:`~ftp.planner.budget.Estimate`).
        budget: The budget (:class:`~ftp.planner.budget.Budget`).
    """

    def __init__(
        self, where: str, need: str, fields: str, estimate: object = None, budget: object = None
    ) -> None:
        self.where = where
        self.need = need
        self.fields = fields
        self.estimate = estimate
        self.budget = budget
        super().__init__(
            f"{where}: the problem {need}; it grows with {fields} "
            "(lower steps or substeps, raise spacing_deg)"
        )
