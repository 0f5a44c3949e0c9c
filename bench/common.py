"""Shared measurements of the benchmarks.

Only the public API of ``ftp`` is used here (``ftp.load_task``, ``ftp.plan``,
``ftp.verify``, ``Plan.timings``, ``Plan.alternate_steps``, ``Task`` and
``PlannerSettings`` fields), so that the benchmarks run unchanged on any
implementation of the planner's hot path.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import platform
import resource
import statistics
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TypeVar

import ftp  # first: it sets OMP_WAIT_POLICY before Pinocchio loads libgomp

# isort: split
import numpy as np
import pinocchio as pin

#: The repository (worktree) the benchmarks belong to.
REPO = Path(__file__).resolve().parent.parent
#: The shipped task files.
TASKS = REPO / "tasks"

T = TypeVar("T")


def pinocchio_fk_jacobian_seconds(robot: ftp.Robot, calls: int = 20000) -> float:
    """Median time of one computeJointJacobians + updateFramePlacements + getFrameJacobian."""
    model, data, fid = robot.model, robot.data, robot.tip_frame_id
    q_batch = np.random.default_rng(0).uniform(-np.pi, np.pi, (calls, robot.n))
    samples = []
    for _ in range(5):
        start = time.perf_counter()
        for q in q_batch:
            pin.computeJointJacobians(model, data, q)
            pin.updateFramePlacements(model, data)
            pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        samples.append((time.perf_counter() - start) / calls)
    return statistics.median(samples)


def runs_text(values: list[float]) -> str:
    """``[runs: 1.00, 2.00]``."""
    return "[runs: " + ", ".join(f"{v:.2f}" for v in values) + "]"


def task_file(name: str) -> Path:
    """The shipped task file ``tasks/NAME.toml``."""
    return TASKS / f"{name}.toml"


def load_shipped(name: str) -> ftp.Task:
    """Load the shipped task ``tasks/NAME.toml``."""
    return ftp.load_task(task_file(name))


def with_settings(task: ftp.Task, steps: int | None = None, **settings: Any) -> ftp.Task:
    """A copy of ``task`` with its path samples P and some planner settings changed.

    Uses :func:`dataclasses.replace` on the public ``Task`` and
    ``PlannerSettings`` fields (both validate themselves again).

    Args:
        task: The task.
        steps: New P, or ``None`` to keep the task's.
        **settings: ``PlannerSettings`` fields to change (``spacing_deg=1.0``).
    """
    changes: dict[str, Any] = {}
    if steps is not None:
        changes["steps"] = int(steps)
    if settings:
        changes["settings"] = dataclasses.replace(task.settings, **settings)
    return dataclasses.replace(task, **changes) if changes else task


def timed(fn: Callable[[], T]) -> tuple[float, T]:
    """``(wall seconds, result)`` of one call."""
    start = time.perf_counter()
    result = fn()
    return time.perf_counter() - start, result


def repeated(fn: Callable[[], T], repeats: int, slow_s: float) -> tuple[list[float], T]:
    """Time ``fn`` once, then ``repeats - 1`` more times if the first run took under ``slow_s``.

    Returns:
        The wall times of all runs [s] and the first run's result.
    """
    first_s, result = timed(fn)
    walls = [first_s]
    if first_s < slow_s:
        for _ in range(max(repeats, 1) - 1):
            walls.append(timed(fn)[0])
    return walls, result


def subprocess_env(**extra: str) -> dict[str, str]:
    """This environment, with this worktree first on PYTHONPATH, plus ``extra``.

    Subprocesses then import the same ``ftp`` as the benchmark does, whatever
    the venv's editable install points at.
    """
    env = dict(os.environ)
    parts = [str(REPO)] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]
    env["PYTHONPATH"] = os.pathsep.join(dict.fromkeys(parts))
    env.update(extra)
    return env


def ftp_command() -> list[str]:
    """The ``ftp`` command line as a whole process: this interpreter, ``-m ftp.cli``."""
    return [sys.executable, "-m", "ftp.cli"]


def whole_process_seconds(
    argv: Sequence[str],
    repeats: int,
    env: dict[str, str] | None = None,
    ok_codes: Sequence[int] = (0,),
    codes: list[int] | None = None,
) -> list[float]:
    """Wall times of ``repeats`` runs of a command [s].

    Args:
        argv: The command.
        repeats: Runs.
        env: Its environment (default :func:`subprocess_env`).
        ok_codes: Exit codes that count as a run (``ftp plan`` exits 3 or 4
            for a verdict, not an error).
        codes: When given, each run's exit code is appended to it.

    Raises:
        RuntimeError: If a run exits otherwise (its stderr is in the message).
    """
    walls = []
    for _ in range(repeats):
        start = time.perf_counter()
        done = subprocess.run(
            list(argv), env=env or subprocess_env(), capture_output=True, text=True, cwd=REPO
        )
        walls.append(time.perf_counter() - start)
        if codes is not None:
            codes.append(done.returncode)
        if done.returncode not in ok_codes:
            raise RuntimeError(f"{' '.join(argv)} exited {done.returncode}:\n{done.stderr[-2000:]}")
    return walls


def run_json_worker(argv: Sequence[str], env: dict[str, str] | None = None) -> dict[str, Any]:
    """Run a worker subprocess that prints one JSON object as its last stdout line.

    Raises:
        RuntimeError: If the worker fails.
    """
    done = subprocess.run(
        list(argv), env=env or subprocess_env(), capture_output=True, text=True, cwd=REPO
    )
    if done.returncode != 0 or not done.stdout.strip():
        raise RuntimeError(
            f"worker {' '.join(argv)} exited {done.returncode}:\n{done.stderr[-2000:]}"
        )
    result: dict[str, Any] = json.loads(done.stdout.strip().splitlines()[-1])
    return result


def peak_rss_mib() -> float:
    """Peak resident set size of this process so far [MiB] (Linux: ru_maxrss in KiB)."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / (1024.0 * 1024.0) if sys.platform == "darwin" else peak / 1024.0


def fit_exponent(x: Sequence[float], y: Sequence[float]) -> float:
    """Least-squares slope of log y against log x (NaN with fewer than two usable points)."""
    pairs = [(a, b) for a, b in zip(x, y) if a > 0 and b > 0]
    if len(pairs) < 2:
        return math.nan
    lx, ly = np.log([a for a, _ in pairs]), np.log([b for _, b in pairs])
    return float(np.polyfit(lx, ly, 1)[0])


def ftp_source_mentions(word: str) -> bool:
    """Whether any source file of the imported ``ftp`` package contains ``word``."""
    root = Path(ftp.__file__).resolve().parent
    return any(word in p.read_text(errors="ignore") for p in root.rglob("*.py"))


def machine() -> dict[str, Any]:
    """What the numbers were measured on (the machine is shared: load averages included)."""
    commit = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=REPO
    ).stdout.strip()
    return {
        "python": platform.python_version(),
        "platform": platform.platform(),
        "cpus": os.cpu_count(),
        "load_avg": [round(v, 2) for v in os.getloadavg()],
        "ftp": str(Path(ftp.__file__).resolve().parent),
        "commit": commit,
        "date": time.strftime("%Y-%m-%d %H:%M:%S"),
    }
