"""Reading a result directory back, checked as a set: :class:`SavedPlan`.

``task.json`` is the task as planned (steps and settings filled in, robot
file paths made absolute) and ``robot.urdf`` the exact URDF the planner
loaded. :func:`load_saved_plan` checks ``plan.npz``, ``task.json``,
``robot.urdf`` and ``trajectory.csv`` against ``manifest.json``, and reads the
trajectory from ``trajectory.csv`` (the file a controller runs), validated
against the robot's joint names and the plan's step times.

Every file is read as data that may be hostile: opened relative to the
directory, never through a link, regular files only
(:func:`ftp.bounded.read_in_dir`); each read is bounded
(:mod:`ftp.results.limits`) and checked against its digest before it is
parsed; JSON nesting is bounded, ``summary.json``'s fields are checked for
their types (:mod:`ftp.results.summary`), and ``plan.npz`` is opened member
by member with :func:`ftp.bounded.read_npz`, never with :func:`numpy.load`.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from ..bounded import entry_exists, parse_json, read_in_dir, read_npz
from ..exceptions import FtpError, ResultFileError
from ..execution.recovery import Recovery, recover_planned
from ..io import dir_lock
from ..model.robot import Robot
from ..model.self_collision import MAX_SRDF_BYTES
from ..planner import Budget, PlanningProblem
from ..settings import ControllerSettings
from ..task import Task, parse_task
from .limits import (
    SUMMARY_MAX_BYTES,
    TASK_MAX_BYTES,
    URDF_MAX_BYTES,
    plan_size,
    steps_of,
    trajectory_limit,
)
from .manifest import read_listed, read_manifest
from .names import MANIFEST
from .summary import check_summary, found_of
from .trajectory import parse_trajectory
from .verification import remove_stale_verification

__all__ = ["Prediction", "SavedPlan", "load_plan_arrays", "load_saved_plan"]


def load_plan_arrays(out_dir: str | Path) -> dict[str, np.ndarray]:
    """``plan.npz`` of a result directory, digests unchecked (see :func:`load_saved_plan`).

    The archive is read within the limits its ``task.json`` and
    ``summary.json`` set, like :func:`load_saved_plan` reads it.

    Raises:
        ResultFileError: If a file is missing, too large or malformed.
    """
    out = Path(out_dir)
    task_doc = parse_json(
        out / "task.json", read_in_dir(out, "task.json", TASK_MAX_BYTES, "task.json")
    )
    summary = out / "summary.json"
    steps = steps_of(out / "task.json", task_doc)
    summary_doc = parse_json(
        summary, read_in_dir(out, "summary.json", SUMMARY_MAX_BYTES, "summary.json")
    )
    size = plan_size(summary, check_summary(summary, summary_doc, steps), steps)
    path = out / "plan.npz"
    data = read_in_dir(out, "plan.npz", size.npz_limit(), "plan of this task")
    return read_npz(path, data, size.specs())


class Prediction(NamedTuple):
    """What the planner predicted a best-effort trajectory tolerates (``summary.json``).

    Attributes:
        overall: Rate-weighted share of (joint, instant) failures, in [0, 1].
        per_joint: Share of each joint's failure instants (n,), in [0, 1].
    """

    overall: float
    per_joint: tuple[float, ...]


def _prediction(path: Path, doc: Any, joint_names: list[str]) -> Prediction | None:
    """``predicted_tolerated`` of a (parsed) ``summary.json``, checked, or ``None``."""
    value = doc.get("predicted_tolerated") if isinstance(doc, dict) else None
    if value is None:
        return None

    def share(x: Any) -> bool:
        return isinstance(x, (int, float)) and not isinstance(x, bool) and 0 <= x <= 1

    per_joint = value.get("per_joint") if isinstance(value, dict) else None
    if not (
        isinstance(value, dict)
        and share(value.get("overall"))
        and isinstance(per_joint, dict)
        and list(per_joint) == joint_names
        and all(share(x) for x in per_joint.values())
    ):
        raise ResultFileError(
            path,
            "[predicted_tolerated] must be {overall: share, per_joint: {joint: share}} "
            f"with shares in [0, 1] and the joints {', '.join(joint_names)}",
        )
    return Prediction(float(value["overall"]), tuple(float(x) for x in per_joint.values()))


@dataclass(frozen=True)
class SavedPlan:
    """What a result directory holds for execution and verification.

    Attributes:
        problem: The task as planned and its robot, built once.
        times: Step times (P,) [s], as ``trajectory.csv`` gives them (the
            plan's own when there is no trajectory).
        trajectory: The trajectory (P, n) [rad] read from
            ``trajectory.csv`` (a candidate or a best effort), or ``None``.
        found: Whether the planner found a candidate (``plan.npz``'s
            ``found``; its ``fault_tolerant`` in a directory written before
            ``found`` existed, which meant the same).
        certified: Whether the candidate passed failure injection
            (``summary.json``'s ``certified``).
        manifest_sha256: SHA-256 of the ``manifest.json`` the files were
            checked against.
        trajectory_sha256: SHA-256 of ``trajectory.csv``, or ``None``.
        predicted_tolerated: For a best-effort trajectory, the share of
            failures the planner predicted it tolerates (rate-weighted) and
            per joint, from ``summary.json``; ``None`` otherwise.
    """

    problem: PlanningProblem
    times: np.ndarray
    trajectory: np.ndarray | None
    found: bool
    certified: bool = False
    manifest_sha256: str = ""
    trajectory_sha256: str | None = None
    predicted_tolerated: Prediction | None = None

    @property
    def task(self) -> Task:
        """The task as planned."""
        return self.problem.task

    @property
    def fault_tolerant(self) -> bool:
        """Whether the plan's trajectory is fault tolerant: a candidate that passed injection."""
        return self.found and self.certified

    def recovery(
        self, joint: int | str, t: float, controller: ControllerSettings | None = None
    ) -> Recovery:
        """The executor's run with ``joint`` locking at ``t`` [s] (``ftp verify``'s run for it).

        See :func:`ftp.execution.recovery.recover` and :meth:`ftp.Plan.recovery`.

        Raises:
            FtpError: If the directory holds no trajectory, the joint is
                unknown or ``t`` lies outside the path.
        """
        if self.trajectory is None:
            raise FtpError("this result directory holds no trajectory to recover from")
        return recover_planned(self.problem, self.times, self.trajectory, joint, t, controller)


#: The budget of a problem read back for verification or viewing, not planned again.
_NOT_PLANNED = Budget(max_memory_bytes=sys.float_info.max, max_evaluations=sys.float_info.max)


def _robot_from_directory(
    out: Path, doc: dict[str, Any], urdf_data: bytes | None, srdf_data: bytes | None
) -> Any:
    """``task.json``'s table with a URDF or xacro robot replaced by ``DIR/robot.urdf``.

    A directory may come from someone else, and its ``task.json`` can name any
    file as the robot: untrusted, the robot is rebuilt from the directory's
    own ``robot.urdf`` (the exact URDF that was planned, checked against the
    manifest; plain data, loaded with the safe mesh rules), so no file
    outside the directory is opened; its SRDF, if it had one, is
    ``DIR/robot.srdf`` (for an example-robot-data model too, which is loaded
    by name), and ``package_dirs`` are dropped. A malformed table is left for
    the parser to refuse.

    Raises:
        ResultFileError: If the robot is a file and ``robot.urdf`` (or its
            SRDF, ``robot.srdf``) is not listed.
    """
    robot = doc.get("robot") if isinstance(doc, dict) else None
    if not isinstance(robot, dict):
        return doc
    out = out.resolve()  # task.json's paths resolve against DIR itself: name them absolutely
    # package directories name places outside the directory: never taken from it
    saved = {k: v for k, v in robot.items() if k not in ("package_dirs", "trusted")}
    if {"urdf", "xacro"} & robot.keys():
        if urdf_data is None:
            raise ResultFileError(out / "robot.urdf", f"missing (not listed in {MANIFEST})")
        saved = {"urdf": str(out / "robot.urdf"), "tip": robot.get("tip")}
    if "srdf" in robot:
        if srdf_data is None:
            raise ResultFileError(out / "robot.srdf", f"missing (not listed in {MANIFEST})")
        saved["srdf"] = str(out / "robot.srdf")
    return {**doc, "robot": saved}


def _check_robot_unchanged(out: Path, task: Task, robot: Robot, urdf_data: bytes | None) -> None:
    """Trusted: the robot file ``task.json`` names must still give the URDF planned."""
    if urdf_data is not None and task.robot.source != "model":
        if robot.urdf_text != urdf_data.decode(errors="replace"):
            raise FtpError(
                f"{out}: the robot file {task.robot.location} changed since it was planned "
                "(its URDF differs from robot.urdf here); plan again"
            )


def load_saved_plan(out_dir: str | Path, trust_robot_files: bool = False) -> SavedPlan:
    """Read a result directory written by :func:`ftp.results.save_plan`, checked as a set.

    Untrusted (the default), a URDF or xacro robot is rebuilt from the
    directory's own ``robot.urdf`` with the safe rules and no file outside the
    directory is opened; with ``trust_robot_files`` the robot file
    ``task.json`` names is loaded again and must give the URDF planned. A
    ``trusted`` recorded in ``task.json`` is ignored (the directory may come
    from someone else).

    Every file ``manifest.json`` lists among ``plan.npz``, ``task.json``,
    ``robot.urdf`` and ``trajectory.csv`` must match its digest; the
    trajectory is the one in ``trajectory.csv``. A ``verify.json`` of another
    plan is removed.

    Raises:
        FtpError: If the directory, ``manifest.json``, ``plan.npz`` or
            ``task.json`` is missing or unreadable, a file changed since
            planning, or ``trajectory.csv`` is malformed (a
            :class:`~ftp.exceptions.ResultFileError` naming the file, line
            and column).
        ResultBusy: If another process is writing the directory.
    """
    with dir_lock(out_dir, create=False) as out:
        listed, manifest_digest = read_manifest(out)
        for name in ("plan.npz", "task.json", "summary.json"):
            if name not in listed:
                raise ResultFileError(out / MANIFEST, f"does not list {name}")
        task_data = read_listed(out, "task.json", listed, TASK_MAX_BYTES)
        summary_data = read_listed(out, "summary.json", listed, SUMMARY_MAX_BYTES)
        assert task_data is not None and summary_data is not None
        doc = parse_json(out / "task.json", task_data)
        steps = steps_of(out / "task.json", doc)
        summary_path = out / "summary.json"
        summary = check_summary(summary_path, parse_json(summary_path, summary_data), steps)
        size = plan_size(summary_path, summary, steps)
        npz_data = read_listed(out, "plan.npz", listed, size.npz_limit())
        urdf_data = read_listed(out, "robot.urdf", listed, URDF_MAX_BYTES)
        srdf_data = read_listed(out, "robot.srdf", listed, MAX_SRDF_BYTES)
        assert npz_data is not None
        npz_path = out / "plan.npz"
        arrays = read_npz(
            npz_path,
            npz_data,
            size.specs(),
            required=("times",),
            read=("times", "found", "fault_tolerant"),
        )
        times = arrays["times"].astype(float)
        # ``found``; written as ``fault_tolerant`` before it existed (the same verdict)
        verdict = arrays.get("found", arrays.get("fault_tolerant"))
        if verdict is None:
            raise ResultFileError(npz_path, "no member 'found.npy'")
        found = bool(verdict)
        if found != found_of(summary):
            raise ResultFileError(
                npz_path,
                f"member 'found.npy' is {str(found).lower()}, summary.json says "
                f"{str(found_of(summary)).lower()}",
            )
        if not np.all(np.isfinite(times)):
            raise ResultFileError(npz_path, "member 'times.npy': not all finite")
        if not trust_robot_files:
            doc = _robot_from_directory(out, doc, urdf_data, srdf_data)
        task = parse_task(doc, str(out / "task.json"), out)
        task = replace(task, robot=replace(task.robot, trusted=trust_robot_files))
        expected = task.times()
        if times.shape != expected.shape or not np.allclose(times, expected, rtol=0, atol=1e-9):
            raise ResultFileError(
                npz_path,
                f"member 'times.npy': not the task's {len(expected)} step times over "
                f"{task.duration:g} s (task.json)",
            )
        robot = task.build_robot()
        if trust_robot_files:
            _check_robot_unchanged(out, task, robot, urdf_data)
        names = list(robot.joint_names)
        predicted = _prediction(out / "summary.json", summary, names)
        csv_path = out / "trajectory.csv"
        trajectory = trajectory_digest = None
        if "trajectory.csv" in listed:
            # the digest is checked before a byte of it is parsed
            data = read_listed(out, "trajectory.csv", listed, trajectory_limit(names, len(times)))
            assert data is not None
            times, trajectory = parse_trajectory(csv_path, data, names, times)
            trajectory_digest = str(listed["trajectory.csv"]["sha256"])
        elif entry_exists(out, "trajectory.csv"):
            raise ResultFileError(
                csv_path, f"not listed in {MANIFEST}: the plan found no trajectory"
            )
        remove_stale_verification(out, manifest_digest)
        # not planned again here: the planning budget does not apply (the files are bounded)
        problem = PlanningProblem.from_task(task, robot=robot, budget=_NOT_PLANNED)
        return SavedPlan(
            problem,
            times,
            trajectory,
            found,
            bool(summary["certified"]) and found,
            manifest_digest,
            trajectory_digest,
            predicted,
        )
