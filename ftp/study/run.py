"""A sweep run: skip the points already done, plan the rest on the engine, write the table.

``DIR/<id>/`` holds each point's result files (``ftp plan``'s, no figures)
and its completion record; ``DIR/sweep.csv`` has one row per point, in grid
order, rewritten as points arrive; ``DIR/map.png`` draws the answer at the
end (:mod:`ftp.study.maps`).

``DIR`` is written only when it is new, empty, or holds an ftp sweep (a
``sweep.csv`` with this module's header, or nothing but point directories);
``sweep.csv`` and ``map.png`` there must be regular files, and every point's
directory passes :meth:`~ftp.study.store.PointStore.inspect`: all of it is
checked before any work, and nothing is followed through a symbolic link.
"""

from __future__ import annotations

import csv
import io
import json
import os
import stat
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..exceptions import FtpError, ResultFileError
from ..io import LOCK_NAME, dir_lock, write_file
from ..model.task_robot import robot_text
from ..progress import Progress
from .engine import DEFAULT_RETRIES, Job, dask_client, run_jobs
from .point import PointOutcome, PointRow, plan_point
from .spec import Sweep, SweepPoint
from .store import POINT_DIR, PointStore, is_temporary, point_key, read_regular

if TYPE_CHECKING:
    from ..task import RobotSpec

__all__ = ["COLUMNS", "SweepResult", "check_sweep_dir", "run_sweep", "sweep_csv"]

#: The columns after ``id`` and the varied fields: ``found`` (a candidate), ``fault_tolerant``
#: (a candidate certified by failure injection), ``certified``, ...
COLUMNS = (
    "found",
    "fault_tolerant",
    "certified",
    "tolerated_share",
    "share_source",
    "blocking_joints",
    "limit_margin_deg",
    "sigma_factor",
    "plan_s",
    "error",
)
#: The columns of a ``sweep.csv`` written before ``found`` existed (recognised, then rewritten).
_OLD_COLUMNS = COLUMNS[1:]
#: The files of a sweep in ``DIR`` besides the points' directories.
TABLE, MAP = "sweep.csv", "map.png"
#: Most of ``sweep.csv`` read to recognise its header [bytes].
_HEADER_BYTES = 64 << 10


@dataclass(frozen=True)
class SweepResult:
    """A finished run.

    Attributes:
        points: The grid's points, in order.
        rows: Each point's row (same order); ``None`` for a point that could
            not be run (its worker kept dying, or it raised: ``failures``).
        skipped: Points found done before the run.
        failures: ``(point id, message)`` of the points that could not be run.
    """

    points: list[SweepPoint]
    rows: list[PointRow | None]
    skipped: int
    failures: list[tuple[str, str]]


def _cell(value: Any) -> Any:
    if value is None:
        return ""
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, (list, tuple, dict)):
        return json.dumps(value)
    return value


def sweep_csv(sweep: Sweep, points: list[SweepPoint], rows: list[PointRow | None]) -> bytes:
    """``sweep.csv``: ``id``, one column per varied field, then :data:`COLUMNS`."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["id", *sweep.fields, *COLUMNS])
    for point, row in zip(points, rows):
        if row is None:
            continue
        cells = [
            row.found,
            row.fault_tolerant,
            row.certified if row.found is not None else None,
            row.tolerated_share,
            row.share_source,
            ";".join(row.blocking_joints),
            row.limit_margin_deg,
            row.sigma_factor,
            row.plan_s,
            row.error,
        ]
        writer.writerow([point.id, *(_cell(v) for _, v in point.values), *map(_cell, cells)])
    return buf.getvalue().encode()


def _is_sweep_table(path: Path) -> bool:
    """Whether ``path`` is a regular file whose first line is a ``sweep.csv`` header.

    Raises:
        FtpError: If it is a symbolic link or not a regular file.
    """
    try:
        head = read_regular(path, _HEADER_BYTES, head=True)
    except ResultFileError as exc:
        raise FtpError(
            f"{exc}; ftp replaces only the {TABLE} it wrote (valid: remove it)"
        ) from None
    line = head.split(b"\n", 1)[0].decode("utf-8", "replace")
    return line.startswith("id,") and (
        line.endswith("," + ",".join(COLUMNS)) or line.endswith("," + ",".join(_OLD_COLUMNS))
    )


def check_sweep_dir(out: str | Path) -> None:
    """Refuse ``out`` unless it is new, empty, or holds an ftp sweep.

    An ftp sweep: a ``sweep.csv`` that ftp wrote (its header), or only
    point directories (``p007``: a run killed before its first table). Its
    ``map.png``, if any, must be a regular file.

    Raises:
        FtpError: Naming ``out`` and what it holds.
    """
    out = Path(out)
    try:
        mode = os.lstat(out).st_mode
    except FileNotFoundError:
        return
    if stat.S_ISLNK(mode) or not stat.S_ISDIR(mode):
        what = "a symbolic link" if stat.S_ISLNK(mode) else "not a directory"
        raise FtpError(f"--out {out}: is {what} (valid: a directory, or a new name)")
    entries = sorted(n for n in os.listdir(out) if n != LOCK_NAME and not is_temporary(n))
    if MAP in entries and not stat.S_ISREG(os.lstat(out / MAP).st_mode):
        raise FtpError(f"{out / MAP}: not a regular file; ftp replaces only the {MAP} it wrote")
    if TABLE in entries and _is_sweep_table(out / TABLE):
        return
    foreign = [n for n in entries if not POINT_DIR.fullmatch(n)]
    if foreign:
        shown = ", ".join(foreign[:3]) + (", ..." if len(foreign) > 3 else "")
        raise FtpError(
            f"--out {out}: not empty and not an ftp sweep (it holds {shown}); ftp writes only "
            "into a new or empty directory or one an ftp sweep wrote (valid: another --out)"
        )


def run_sweep(
    sweep: Sweep,
    out: str | Path,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: Progress | None = None,
    report: Callable[[str], None] | None = None,
    retries: int = DEFAULT_RETRIES,
    figure: bool = True,
    points: list[SweepPoint] | None = None,
) -> SweepResult:
    """Plan every point of ``sweep`` not already done in ``out``; write the table and map.

    Args:
        sweep: The sweep.
        out: Result directory (``DIR``).
        workers: Local cluster size (default: one worker per core).
        scheduler: A running scheduler's address instead of a local cluster.
        progress: Called as ``progress("points", done, total)``.
        report: Called with ``"N of M points already done"`` before any work.
        retries: Retries of a point whose planning raised unexpectedly.
        figure: Write ``map.png``.
        points: ``sweep.points()``, when the caller has built them already.

    Raises:
        TaskFileError: If a point's task or robot is invalid (before any
            work; a robot's error names the sweep file and the field).
        FtpError: If the cluster cannot be set up or reached, or ``out`` or
            a point's directory holds what ftp did not write
            (:func:`check_sweep_dir`, :meth:`PointStore.inspect`; before any
            work).
        ResultBusy: If another process is writing ``out``.
    """
    out = Path(out)
    if points is None:
        points = sweep.points()  # every point validated before anything is written
    texts: dict[RobotSpec, str | None] = {}  # each robot expanded once, here
    for point in points:
        if point.task.robot not in texts:
            try:
                texts[point.task.robot] = robot_text(point.task.robot)
            except FtpError as exc:  # a xacro argument it cannot expand with, say
                raise sweep.robot_error(exc, point) from None
    keys = [point_key(p.task, texts[p.task.robot]) for p in points]
    store = PointStore(out)
    check_sweep_dir(out)  # no lock taken through a link
    with dir_lock(out):
        check_sweep_dir(out)
        rows: list[PointRow | None] = [store.done(p.id, k) for p, k in zip(points, keys)]
        skipped = sum(r is not None for r in rows)
        if report is not None:
            report(f"{skipped} of {len(points)} points already done")
        done = skipped
        if progress is not None:
            progress("points", done, len(points))
        index = {k: i for i, k in enumerate(keys)}
        failures: list[tuple[str, str]] = []
        todo = [
            Job(k, (p.task, texts[p.task.robot]))
            for p, k, r in zip(points, keys, rows)
            if r is None
        ]

        def on_result(job: Job, value: Any, error: BaseException | None) -> None:
            nonlocal done
            i = index[job.key]
            point = points[i]
            if error is not None:  # not recorded: a re-run tries it again
                failures.append((point.id, f"{type(error).__name__}: {error}"))
            else:
                assert isinstance(value, PointOutcome)
                store.record(point.id, job.key, dict(point.values), value)
                rows[i] = value.row
                write_file(out / "sweep.csv", sweep_csv(sweep, points, rows))
            done += 1
            if progress is not None:
                progress("points", done, len(points))

        if todo:
            with dask_client(workers, scheduler) as client:
                run_jobs(client, plan_point, todo, on_result, retries)
        write_file(out / "sweep.csv", sweep_csv(sweep, points, rows))
        if figure:
            from .maps import sweep_map

            write_file(out / "map.png", sweep_map(sweep, points, rows))
    return SweepResult(points, rows, skipped, failures)
