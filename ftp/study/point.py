"""One point of a study, planned on a worker: its verdict row and its result files.

:func:`plan_point` is what a Dask worker runs. It takes a
:class:`~ftp.task.Task` and its robot as URDF text (plain data) and returns a :class:`PointOutcome`
(plain data too): the row of ``sweep.csv`` and the bytes of the files
:func:`ftp.results.plan_files` makes, so that the client alone writes the
result directory (atomically, once) and the worker needs no access to it.

A worker builds each arm once (:func:`worker_arm`): the points of a sweep
over placements, obstacles or paths share their arm, and only its world
(task space, limits, obstacles) is built per point.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from typing import Any

from ..exceptions import FtpError, one_line
from ..model.arm import Arm
from ..task import RobotSpec, Task

__all__ = ["ARMS_KEPT", "PointOutcome", "PointRow", "plan_point", "worker_arm"]

#: Arms a worker process keeps (the most recently used first out when full).
ARMS_KEPT = 4
#: This process's arms, by robot source and URDF text (see :func:`worker_arm`).
_arms: dict[tuple[RobotSpec, str | None], Arm] = {}


@dataclass(frozen=True)
class PointRow:
    """What planning one point found.

    Attributes:
        found: Whether the planner found a candidate trajectory (``None``
            when the point could not be planned: ``error`` says why); it is
            fault tolerant (:attr:`fault_tolerant`) once certified.
        certified: Whether its trajectory passed failure injection.
        tolerated_share: Share of single-joint failures tolerated: the
            certificate's chosen round (tolerated / injected) when a
            candidate was found, else the best effort's
            predicted share, else ``None``.
        share_source: ``"certificate"``, ``"best_effort"`` or ``""``.
        blocking_joints: The joints (URDF names) whose tolerant sets block
            every path, when no candidate was found.
        limit_margin_deg: Joint-limit margin of the chosen certification round [deg].
        sigma_factor: Singular-value margin factor of the chosen round.
        plan_s: Planning and certification wall time [s].
        error: Why the point could not be planned, or ``""``.
    """

    found: bool | None
    certified: bool = False
    tolerated_share: float | None = None
    share_source: str = ""
    blocking_joints: tuple[str, ...] = ()
    limit_margin_deg: float | None = None
    sigma_factor: float | None = None
    plan_s: float = 0.0
    error: str = ""

    @property
    def fault_tolerant(self) -> bool | None:
        """Whether the point has a fault-tolerant trajectory: a certified candidate."""
        return None if self.found is None else self.found and self.certified

    def record(self) -> dict[str, Any]:
        """JSON-ready record (``point.json``'s ``row``)."""
        out = asdict(self)
        out["blocking_joints"] = list(self.blocking_joints)
        return out

    @classmethod
    def from_record(cls, record: Any) -> PointRow:
        """The row of :meth:`record`, its fields' types checked.

        A record written before ``found`` existed holds it as
        ``fault_tolerant`` (which then meant a candidate found) and is read
        the same.

        Raises:
            ValueError: If ``record`` is not such a row (a damaged ``point.json``).
        """
        optional_number = (type(None), int, float)
        if isinstance(record, dict) and "found" not in record and "fault_tolerant" in record:
            record = {("found" if k == "fault_tolerant" else k): v for k, v in record.items()}
        types = {
            "found": (type(None), bool),
            "certified": (bool,),
            "tolerated_share": optional_number,
            "share_source": (str,),
            "blocking_joints": (list,),
            "limit_margin_deg": optional_number,
            "sigma_factor": optional_number,
            "plan_s": (int, float),
            "error": (str,),
        }
        ok = (
            isinstance(record, dict)
            and set(record) == set(types)
            and all(isinstance(record[k], t) for k, t in types.items())
            and all(isinstance(j, str) for j in record["blocking_joints"])
            and not any(isinstance(record[k], bool) for k in ("tolerated_share", "plan_s"))
        )
        if not ok:
            raise ValueError(f"not a point row: {record!r:.80}")
        return cls(**{**record, "blocking_joints": tuple(record["blocking_joints"])})


@dataclass(frozen=True)
class PointOutcome:
    """A planned point: its row and its result files (name -> bytes, in write order).

    Attributes:
        row: The verdict row.
        files: The result files; empty when the point could not be planned.
    """

    row: PointRow
    files: dict[str, bytes] = field(default_factory=dict, repr=False)


def plan_point(task: Task, urdf_text: str | None = None) -> PointOutcome:
    """Plan and certify one task with a best effort (``ftp.plan(task, best_effort=True)``).

    Errors the task causes (:class:`~ftp.exceptions.FtpError`: an unreachable
    path, a budget exceeded) are the row's ``error``; anything else is raised,
    for the engine to retry.

    Args:
        task: The point's task.
        urdf_text: Its robot as URDF text (:func:`ftp.model.task_robot.robot_text`,
            made where the sweep runs), so that the robot file need not be
            on this machine; ``None`` reads the file (or for a model).

    Returns:
        The row and the result files (:meth:`ftp.pipeline.Outcome.files`, no figures).
    """
    from ..pipeline import PlanOptions, plan_task

    clock = time.perf_counter()
    try:
        outcome = plan_task(task, PlanOptions(best_effort=True), worker_arm(task, urdf_text))
    except FtpError as exc:
        return PointOutcome(
            PointRow(None, plan_s=time.perf_counter() - clock, error=one_line(str(exc)))
        )
    plan_s = time.perf_counter() - clock
    result = outcome.plan
    share: float | None = None
    source = ""
    margin = sigma = None
    certificate = result.certificate
    if result.found and certificate is not None:
        chosen = certificate.rounds[certificate.chosen_round]
        share = chosen.tolerated / chosen.injected if chosen.injected else None
        source = "certificate"
        margin = float(chosen.summary()["limit_margin_deg"])
        sigma = float(chosen.margins.sigma_factor)
    elif result.best_effort is not None:
        share, source = float(result.best_effort.predicted_tolerated), "best_effort"
    blocking = tuple(result.blocking.blocking_joints) if result.blocking is not None else ()
    files = outcome.files(figures=False)
    row = PointRow(
        bool(result.found),
        bool(result.certified),
        None if share is None else round(share, 6),
        source,
        blocking,
        None if margin is None else round(margin, 6),
        sigma,
        round(plan_s, 3),
    )
    return PointOutcome(row, files)


def worker_arm(task: Task, urdf_text: str | None) -> Arm:
    """The task's arm, built once per worker process for each robot source.

    An arm is not modified by planning (each task's world copies what it
    changes), so the points of a sweep on one arm share it. At most
    :data:`ARMS_KEPT` arms are kept.

    Args:
        task: The point's task (its ``[robot]`` table is the key).
        urdf_text: Its robot as URDF text (part of the key: a xacro argument
            swept changes it).

    Raises:
        TaskFileError: If the arm cannot be built (nothing is kept then).
    """
    key = (task.robot, urdf_text)
    arm = _arms.pop(key, None)
    if arm is None:
        arm = task.build_arm(urdf_text)
    _arms[key] = arm  # most recently used last
    while len(_arms) > ARMS_KEPT:
        del _arms[next(iter(_arms))]
    return arm
