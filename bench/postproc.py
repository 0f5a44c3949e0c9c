"""Benchmark: the numbers after the executor, and the save, old code path against new (issue 25).

Plans ``tasks/planar3r_paredis.toml`` once (uncertified), runs the executor on
its certification's failures (every step and two instants between: 1 + 3 x
598 = 1,795 runs of 1,501 ticks) once, then times on that one record, in one
process, alternating old and new ``--repeats`` times (medians):

- ``AfterFailure``'s per-run numbers (the clearances, unchanged, left out):
  the numpy code before (kept here) against :func:`ftp.execution.after_failure.run_numbers`;
- every run's first event: ``first_event`` run by run as before (kept here)
  against :func:`ftp.execution.events.first_events`;
- ``VelocityMaxima`` and ``AccelerationMaxima`` (with the task's velocity
  limits and, for the acceleration, a limit of 2,000 deg/s^2 on every joint):
  the chunked numpy code before against :func:`ftp.execution.maxima.run_maxima`;
- ``plan.npz``: ``np.savez_compressed`` against :func:`ftp.io.npz_bytes`
  (time and size).

Each pair is checked equal before it is timed. ``--imports REF`` also times
``python -X importtime -c "import ftp.cli.plan, ftp.pipeline"`` for this
worktree and the commit REF (``git archive``), alternating, medians.

Run (from the repository root)::

    FTP_THREADS=1 PYTHONPATH=. .venv/bin/python bench/postproc.py --repeats 5 --imports main
"""

from __future__ import annotations

import argparse
import io
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from common import load_shipped, machine, subprocess_env
from first_run import export_commit

import ftp
from ftp.certification import certification_instants
from ftp.execution.acceleration import (
    AccelerationMaxima,
    acceleration_ratios,
    lock_steps,
    step_ticks,
)
from ftp.execution.after_failure import run_numbers
from ftp.execution.control import Execution, Executor, Failure, JointReference
from ftp.execution.events import Event, first_events
from ftp.execution.maxima import run_maxima
from ftp.execution.resolution import DampedLeastSquares
from ftp.execution.velocity import (
    VelocityMaxima,
    velocity_ratios,
)
from ftp.io import npz_bytes
from ftp.model.robot import Robot
from ftp.results.document import plan_arrays

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
# the code before (ftp 8210905), to time it: the tests' oracles, and below
from test_records import oracle_first_event as old_first_event  # noqa: E402
from test_records import oracle_run_numbers  # noqa: E402

#: AfterFailure's per-run numbers compared and timed.
NUMBERS = ("lock_tick", "velocity_jump", "extra_path", "sigma_min", "limit_distance")


def old_maxima(run: Execution, velocity: np.ndarray, acceleration: np.ndarray) -> list[Any]:
    """``VelocityMaxima.of`` and ``AccelerationMaxima.of`` as they were (chunks of 64 runs)."""
    nominal_v = velocity_ratios(run.times, run.postures[0], velocity).max(axis=0, initial=0.0)
    nominal_a = acceleration_ratios(run.times, run.postures[0], acceleration).max(
        axis=0, initial=0.0
    )
    after_v, after_a, steps = (np.zeros(len(velocity)) for _ in range(3))
    for start in range(1, run.postures.shape[0], 64):
        chunk = list(range(start, min(start + 64, run.postures.shape[0])))
        ratios = velocity_ratios(run.times, run.postures[chunk], velocity)
        failed = np.asarray(run.locked[chunk, :-1].any(axis=2))
        after_v = np.maximum(
            after_v, np.where(failed[:, :, None], ratios, 0.0).max(axis=(0, 1), initial=0.0)
        )
    for start in range(1, run.postures.shape[0], 64):
        chunk = list(range(start, min(start + 64, run.postures.shape[0])))
        ratios = acceleration_ratios(run.times, run.postures[chunk], acceleration)
        locked = np.asarray(run.locked[chunk])
        failed = locked[:, 1:-1].any(axis=2) & ~step_ticks(locked)
        after_a = np.maximum(
            after_a, np.where(failed[:, :, None], ratios, 0.0).max(axis=(0, 1), initial=0.0)
        )
        jumps = lock_steps(run.times, run.postures[chunk], locked)
        steps = np.maximum(steps, jumps.max(axis=0, initial=0.0))
    return [nominal_v, after_v, nominal_a, after_a, steps]


def new_maxima(run: Execution, velocity: np.ndarray, acceleration: np.ndarray) -> list[Any]:
    """The same through one :func:`run_maxima` pass."""
    both = run_maxima(run, velocity, acceleration)
    v = VelocityMaxima.of(run, velocity, maxima=both)
    a = AccelerationMaxima.of(run, acceleration, maxima=both)
    return [v.nominal, v.after_failure, a.nominal, a.after_failure, a.step_at_lock]


def old_npz(**arrays: np.ndarray) -> bytes:
    """``npz_bytes`` as it was."""
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)  # type: ignore[arg-type]
    return buf.getvalue()


# --- the measurements -----------------------------------------------------------------------


def certification_record(name: str) -> tuple[ftp.Plan, Execution]:
    """The plan of ``name`` and the executor's record of its certification's failures."""
    plan = ftp.plan(load_shipped(name), certified=False)
    assert plan.trajectory is not None
    task, robot = plan.problem.task, plan.problem.robot
    law = DampedLeastSquares.from_settings(task.settings, task.controller)
    executor = Executor(robot, task.path, law, task.controller.rate_hz)
    instants = certification_instants(plan.times)
    failures: list[Failure | None] = [None]
    failures += [Failure(j, float(t)) for j in range(robot.n) for t in instants]
    return plan, executor.run(JointReference(plan.times, plan.trajectory), failures)


def side_by_side(
    label: str, old: Callable[[], Any], new: Callable[[], Any], repeats: int
) -> tuple[str, float, float]:
    """Median wall times [s] of ``old`` and ``new``, alternating (a warm-up call of each first)."""
    old(), new()
    olds, news = [], []
    for _ in range(repeats):
        for fn, out in ((old, olds), (new, news)):
            start = time.perf_counter()
            fn()
            out.append(time.perf_counter() - start)
    return label, statistics.median(olds), statistics.median(news)


def import_seconds(root: Path | None) -> float:
    """``ftp.pipeline``'s cumulative import time [s] in a fresh interpreter (-X importtime)."""
    env = subprocess_env() if root is None else subprocess_env(PYTHONPATH=str(root))
    done = subprocess.run(
        [sys.executable, "-X", "importtime", "-c", "import ftp.cli.plan, ftp.pipeline"],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    found = re.search(r"\|\s*(\d+)\s*\|\s*ftp\.pipeline$", done.stderr, re.MULTILINE)
    assert found, done.stderr[-2000:]
    return int(found.group(1)) / 1e6


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--task", default="planar3r_paredis", help="shipped task")
    parser.add_argument("--repeats", type=int, default=5, help="timed runs of each side")
    parser.add_argument("--imports", metavar="REF", help="also time the imports against REF")
    args = parser.parse_args()
    info = machine()
    threads = os.environ.get("FTP_THREADS")
    print(f"commit {info['commit']}, load {info['load_avg']}, FTP_THREADS={threads}")
    plan, run = certification_record(args.task)
    problem = plan.problem
    robot = problem.robot
    tolerance = problem.task.controller.position_tolerance
    margin = problem.task.settings.sigma_min
    print(
        f"record: {run.postures.shape[0]} runs x {run.postures.shape[1]} ticks x {robot.n} joints"
    )
    acceleration = np.full(robot.n, np.deg2rad(2000.0))
    limited = Robot(
        robot.arm,
        robot.space,
        lower=robot.lower,
        upper=robot.upper,
        velocity_limit=robot.velocity_limit,
        acceleration_limit=acceleration,
    )
    rows = range(run.postures.shape[0])

    def old_events() -> list[Event | None]:
        return [old_first_event(run, b, tolerance, margin, robot) for b in rows]

    def old_events_limited() -> list[Event | None]:
        return [old_first_event(run, b, tolerance, margin, limited) for b in rows]

    def old_run_numbers(run: Execution, robot: Robot) -> tuple[np.ndarray, ...]:
        n = oracle_run_numbers(run, robot)
        return tuple(n[k] for k in NUMBERS)  # type: ignore[misc]

    def new_numbers() -> tuple[np.ndarray, ...]:
        n = run_numbers(run, robot)
        return tuple(getattr(n, k) for k in NUMBERS)

    checks: list[tuple[str, Callable[[], Any], Callable[[], Any]]] = [
        ("AfterFailure's per-run numbers", lambda: old_run_numbers(run, robot), new_numbers),
        (
            "first events of all runs (task's limits)",
            old_events,
            lambda: first_events(run, tolerance, margin, robot),
        ),
        (
            "first events, with acceleration limits",
            old_events_limited,
            lambda: first_events(run, tolerance, margin, limited),
        ),
        (
            "velocity + acceleration maxima",
            lambda: old_maxima(run, robot.velocity_limit, acceleration),
            lambda: new_maxima(run, robot.velocity_limit, acceleration),
        ),
    ]
    arrays = plan_arrays(plan)
    rows_out = []
    for label, old, new in checks:
        a, b = old(), new()
        if isinstance(a, list) and a and isinstance(a[0], (Event, type(None))):
            assert a == b, label
        else:
            for x, y in zip(a, b, strict=True):
                np.testing.assert_array_equal(x, y, err_msg=label)
        rows_out.append(side_by_side(label, old, new, args.repeats))
    old_bytes, new_bytes = old_npz(**arrays), npz_bytes(**arrays)
    with np.load(io.BytesIO(old_bytes)) as x, np.load(io.BytesIO(new_bytes)) as y:
        assert x.files == y.files and all(np.array_equal(x[k], y[k]) for k in x.files)
    rows_out.append(
        side_by_side(
            "plan.npz", lambda: old_npz(**arrays), lambda: npz_bytes(**arrays), args.repeats
        )
    )
    print("| step | before [s] | after [s] | x |")
    print("| --- | --- | --- | --- |")
    for label, before, after in rows_out:
        print(f"| {label} | {before:.4f} | {after:.4f} | {before / after:.1f} |")
    print(f"plan.npz: {len(old_bytes) / 1e6:.2f} MB before, {len(new_bytes) / 1e6:.2f} MB after")
    if args.imports:
        with tempfile.TemporaryDirectory() as tmp:
            before_root = export_commit(args.imports, Path(tmp))
            olds, news = [], []
            for _ in range(args.repeats):
                olds.append(import_seconds(before_root))
                news.append(import_seconds(None))
        print(
            f"import ftp.cli.plan, ftp.pipeline (-X importtime, cumulative ftp.pipeline): "
            f"{args.imports} {statistics.median(olds):.2f} s, this {statistics.median(news):.2f} s "
            f"(medians of {args.repeats})"
        )


if __name__ == "__main__":
    main()
