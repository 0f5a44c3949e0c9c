"""A sweep run: skip the points already done, plan the rest on the engine, write the table.

``DIR/<id>/`` holds each point's result files (``ftp plan``'s, no figures)
and its completion record; ``DIR/sweep.csv`` has one row per point, in grid
order, rewritten as points arrive; ``DIR/map.png`` draws the answer at the
end (:mod:`ftp.study.maps`).
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..io import dir_lock, write_file
from ..model.loaders import robot_text
from ..progress import Progress
from .engine import DEFAULT_RETRIES, Job, dask_client, run_jobs
from .point import PointOutcome, PointRow, plan_point
from .spec import Sweep, SweepPoint
from .store import PointStore, point_key

if TYPE_CHECKING:
    from ..task import RobotSpec

__all__ = ["SweepResult", "run_sweep", "sweep_csv"]

#: The columns after ``id`` and the varied fields.
COLUMNS = (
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
            row.fault_tolerant,
            row.certified if row.fault_tolerant is not None else None,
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
        TaskFileError: If a point's task is invalid (before any work).
        FtpError: If the cluster cannot be set up or reached.
        ResultBusy: If another process is writing ``out``.
    """
    out = Path(out)
    if points is None:
        points = sweep.points()  # every point validated before anything is written
    texts: dict[RobotSpec, str | None] = {}  # each robot expanded once, here
    for point in points:
        if point.task.robot not in texts:
            texts[point.task.robot] = robot_text(point.task.robot)
    keys = [point_key(p.task, texts[p.task.robot]) for p in points]
    store = PointStore(out)
    with dir_lock(out):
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
