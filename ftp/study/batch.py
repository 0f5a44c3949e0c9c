"""Headless batch runs: plan and verify many tasks, one summary table.

Each task's results go to ``OUT/<task file stem>/`` (the files of ``ftp plan``
and ``ftp verify``); the table goes to ``OUT/batch.csv`` and ``OUT/batch.md``.
A task file that cannot be read (or whose problem is refused: a value out of
range, over the memory budget) is a row with its error, not the end of the
run; so is a task with no fault-tolerant trajectory, whose ``error`` is the
planner's reason.

The table's ``found`` says whether the planner found a candidate,
``certified`` whether it passed failure injection, and ``fault_tolerant``
both: a trajectory is called fault tolerant only once certified.
"""

from __future__ import annotations

import csv
import glob
import io
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

from ..exceptions import FtpError, one_line
from ..io import write_files
from ..progress import Progress

if TYPE_CHECKING:
    from ..planner import Budget

__all__ = ["BatchRow", "expand_task_paths", "run_batch", "table_csv", "table_markdown"]
COLUMNS = (
    "task",
    "file",
    "dir",
    "found",
    "fault_tolerant",
    "certified",
    "tolerated",
    "injected",
    "tolerated_fraction",
    "max_position_error_m",
    "plan_s",
    "verify_s",
    "error",
)


@dataclass(frozen=True)
class BatchRow:
    """One task's outcome.

    Attributes:
        task: Task name (the file stem when the file could not be read).
        file: The task file; its results are in ``OUT/<file stem>/`` (the
            table's ``dir`` column), named by the file, not by the task name
            a file may set to anything.
        found: Whether the planner found a candidate trajectory (``None``
            after an error).
        certified: Whether the trajectory passed the plan's certification
            (failure injection between the steps too, with repair rounds).
        tolerated: Injected failures tolerated (0 when not verified).
        injected: Injected failures.
        max_position_error: Largest position error over all runs [m], or ``None``.
        plan_s: Planning and certification wall time [s].
        verify_s: Verification wall time [s].
        error: The error that stopped this task (``found`` is then
            ``None``), or why no fault-tolerant trajectory exists
            (``found`` is ``False``), or ``""``.
    """

    task: str
    file: str
    found: bool | None
    certified: bool = False
    tolerated: int = 0
    injected: int = 0
    max_position_error: float | None = None
    plan_s: float = 0.0
    verify_s: float = 0.0
    error: str = ""

    @property
    def fault_tolerant(self) -> bool | None:
        """Whether the task has a fault-tolerant trajectory: a certified candidate.

        ``None`` after an error.
        """
        return None if self.found is None else self.found and self.certified

    @property
    def bad_input(self) -> bool:
        """Whether the task could not be read or its problem was refused."""
        return self.found is None

    @property
    def failed_verification(self) -> bool:
        """Whether a planned trajectory failed certification or verification (CI gates on this)."""
        return bool(self.found and (not self.certified or self.tolerated < self.injected))

    def values(self) -> list[object]:
        """The row's cells, in :data:`COLUMNS` order."""
        fraction = self.tolerated / self.injected if self.injected else None
        return [
            self.task,
            self.file,
            Path(self.file).stem,
            self.found,
            self.fault_tolerant,
            self.certified if self.found else None,
            self.tolerated,
            self.injected,
            None if fraction is None else round(fraction, 4),
            self.max_position_error,
            round(self.plan_s, 2),
            round(self.verify_s, 2),
            self.error,
        ]


def expand_task_paths(patterns: Sequence[str]) -> list[Path]:
    """Task files from paths and glob patterns, in order, without repeats.

    Raises:
        FtpError: If a pattern matches nothing.
    """
    paths: list[Path] = []
    for pattern in patterns:
        matches = sorted(glob.glob(pattern)) if glob.has_magic(pattern) else [pattern]
        if not matches:
            raise FtpError(f"no task file matches {pattern!r}")
        paths += [Path(m) for m in matches if Path(m) not in paths]
    return paths


def _run_one(
    path: Path,
    out: Path,
    steps: int | None,
    spacing_scale: float,
    figures: bool,
    budget: Budget | None,
    refine: bool = True,
) -> BatchRow:
    from ..certification import certification_instants
    from ..execution.verification import verify
    from ..io import dir_lock
    from ..pipeline import PlanOptions, build_problem, run
    from ..planner.structure import check_structure
    from ..planner.verdict import structural_message
    from ..results import save_plan, save_verification
    from ..task import load_task

    try:
        task = load_task(path)
        options = PlanOptions(
            steps=None if steps is None else min(task.steps, steps),
            spacing_deg=task.settings.spacing_deg * spacing_scale,
            budget=budget,
            refine=refine,
        )
        clock = time.perf_counter()
        problem = build_problem(task, options)
        structure = check_structure(problem.robot)  # as ftp plan: a proof, no sweep needed
        if structure.losses:
            reason = "no fault-tolerant trajectory exists: " + structural_message(structure.losses)
            plan_s = time.perf_counter() - clock
            return BatchRow(task.name, str(path), False, plan_s=plan_s, error=one_line(reason))
        result = run(problem, options, structure).plan
        plan_s = time.perf_counter() - clock
        with dir_lock(out / path.stem):  # the plan and its verification as one writer
            save_plan(result, out / path.stem, figures=figures)
            if not result.found:
                reason = result.blocking.message if result.blocking is not None else ""
                return BatchRow(task.name, str(path), False, plan_s=plan_s, error=one_line(reason))
            clock = time.perf_counter()
            check = verify(result, certification_instants(result.times))  # as ftp verify does
            verify_s = time.perf_counter() - clock
            save_verification(out / path.stem, check.summary())
        return BatchRow(
            task.name,
            str(path),
            True,
            result.certified,
            int(check.tolerated.sum()),
            int(check.tolerated.size),
            check.max_error,
            plan_s,
            verify_s,
        )
    except FtpError as exc:
        return BatchRow(path.stem, str(path), None, error=one_line(str(exc)))


def run_batch(
    paths: Sequence[Path],
    out: str | Path,
    steps: int | None = None,
    spacing_scale: float = 1.0,
    figures: bool = False,
    progress: Progress | None = None,
    budget: Budget | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    refine: bool = True,
) -> list[BatchRow]:
    """Plan and verify every task; write the table; return its rows.

    Args:
        paths: Task files.
        out: Result directory.
        steps: Cap on each task's path steps P (a quick, coarse run).
        spacing_scale: Factor on each task's preimage spacing.
        figures: Also write each plan's figures.
        progress: Called as ``progress("tasks", done, total)``.
        budget: Each task's memory and work budget (the default
            :class:`~ftp.planner.Budget` when ``None``); a task over it is a
            row with its error.
        workers: Run the tasks on a local Dask cluster of this many worker
            processes (:mod:`ftp.study.engine`); in this process, one after
            the other, when neither this nor ``scheduler`` is given.
        scheduler: Run the tasks on the Dask cluster at this address (the
            workers must see the task files and ``out``: they write there).
        refine: Re-check each "none" verdict at a refined resolution
            (:class:`~ftp.pipeline.PlanOptions`' ``refine``).
    """
    if spacing_scale <= 0:
        raise FtpError(f"spacing_scale must be positive (got {spacing_scale})")
    out = Path(out)
    if workers is None and scheduler is None:
        rows = []
        for i, path in enumerate(paths):
            rows.append(_run_one(path, out, steps, spacing_scale, figures, budget, refine))
            if progress is not None:
                progress("tasks", i + 1, len(paths))
    else:
        rows = _run_on_dask(
            paths, out, steps, spacing_scale, figures, budget, workers, scheduler, progress, refine
        )
    write_files(out, {"batch.csv": table_csv(rows), "batch.md": table_markdown(rows)})
    return rows


def _run_on_dask(
    paths: Sequence[Path],
    out: Path,
    steps: int | None,
    spacing_scale: float,
    figures: bool,
    budget: Budget | None,
    workers: int | None,
    scheduler: str | None,
    progress: Progress | None,
    refine: bool = True,
) -> list[BatchRow]:
    """:func:`run_batch`'s tasks on Dask: one job per task file, rows in the files' order."""
    from ..io import sha256_hex
    from .engine import Job, dask_client, run_jobs

    jobs = []
    for path in paths:  # absolute paths: a worker's directory may differ
        args = (path.resolve(), out.resolve(), steps, spacing_scale, figures, budget, refine)
        jobs.append(Job(f"ftp-batch-{sha256_hex(repr(args).encode())[:32]}", args))
    results: dict[str, BatchRow] = {}

    def on_result(job: Job, value: object, error: BaseException | None) -> None:
        path = paths[jobs.index(job)]
        if error is not None or not isinstance(value, BatchRow):
            reason = f"could not be run: {type(error).__name__}: {error}"
            value = BatchRow(path.stem, str(path), None, error=one_line(reason))
        # the file as given (the job had it absolute)
        results[job.key] = replace(value, file=str(path))
        if progress is not None:
            progress("tasks", len(results), len(jobs))

    with dask_client(workers, scheduler) as client:
        run_jobs(client, _run_one, jobs, on_result)
    return [results[job.key] for job in jobs]


def _cell(value: object) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        return f"{value:.3g}"
    return str(value)


def _csv_cell(value: object) -> object:
    if value is None:
        return ""
    return str(value).lower() if isinstance(value, bool) else value


def table_csv(rows: Sequence[BatchRow]) -> bytes:
    """The table as CSV (header :data:`COLUMNS`)."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(COLUMNS)
    for row in rows:  # booleans as in batch.md and JSON: true / false
        writer.writerow([_csv_cell(v) for v in row.values()])
    return buf.getvalue().encode()


def table_markdown(rows: Sequence[BatchRow]) -> bytes:
    """The table as Markdown."""
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + " --- |" * len(COLUMNS)]
    for row in rows:
        lines.append("| " + " | ".join(_cell(v) for v in row.values()) + " |")
    return ("\n".join(lines) + "\n").encode()
