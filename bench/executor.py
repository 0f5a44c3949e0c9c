"""Benchmark: the executor on a certification batch, compiled kernel against the numpy loop.

Each chosen shipped task is planned once (``certified=False``); then the
batch certification runs on its trajectory (the nominal run and every joint
locking at each of ``certification_instants``, 3 per step interval, as
``verify_trajectory`` builds it) is
simulated by ``Executor.run`` with the compiled kernel
(``ftp.kernels.execute_kernel``) and with the numpy loop
(``Executor(..., compiled=False)``), alternately, ``--rounds`` times after an
untimed warm-up of each. Both include the deferred joint-limit and collision
checks of every simulated posture (the same code, coal's share of the run);
the second pair of columns is the same runs without the collision checks
(``check_collisions=False``): the simulation and the joint limits. The table
gives the medians [s], the largest posture difference between the two and
the load average at the start. ``FTP_THREADS`` is honoured.

Run (from the repository root)::

    PYTHONPATH=. .venv/bin/python bench/executor.py
    PYTHONPATH=. .venv/bin/python bench/executor.py --only planar3r_paredis,rmms_circle
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np
from common import load_shipped, runs_text

import ftp
from ftp.certification import certification_instants
from ftp.execution.control import Execution, Executor, Failure, JointReference
from ftp.execution.resolution import DampedLeastSquares

TASKS = ("planar3r_paredis",)


def certification_batch(plan: ftp.Plan) -> tuple[dict[str, Executor], JointReference, list]:
    """The executors by side, the reference and certification's failures.

    Sides: ``compiled`` and ``numpy``, with the collision checks; the same
    with ``-free`` appended, without them.
    """
    task, robot = plan.task, plan.problem.robot
    law = DampedLeastSquares.from_settings(task.settings, task.controller)
    rate = task.controller.rate_hz
    executors = {
        f"{side}{suffix}": Executor(
            robot, task.path, law, rate, check_collisions=not suffix, compiled=side == "compiled"
        )
        for suffix in ("", "-free")
        for side in ("compiled", "numpy")
    }
    failures: list[Failure | None] = [None]
    failures += [
        Failure(j, float(t)) for j in range(robot.n) for t in certification_instants(plan.times)
    ]
    return executors, JointReference(plan.times, plan.trajectory), failures


def timed(executor: Executor, reference: JointReference, failures: list) -> tuple[float, Execution]:
    """Wall time [s] of one ``executor.run`` of the batch, and its record."""
    start = time.perf_counter()
    run = executor.run(reference, failures)
    return time.perf_counter() - start, run


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--only", default=",".join(TASKS), help="comma-separated shipped tasks")
    parser.add_argument("--rounds", type=int, default=3, help="alternations (default 3)")
    args = parser.parse_args()
    print(f"load average {os.getloadavg()[0]:.1f} at the start, {os.cpu_count()} CPUs")
    print("| task | runs | ticks | compiled s | numpy loop s | speed-up "
          "| compiled, no collision checks s | numpy loop, no collision checks s | speed-up "
          "| max posture difference [rad] |")  # fmt: skip
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for name in [n.strip() for n in args.only.split(",") if n.strip()]:
        plan = ftp.plan(load_shipped(name), certified=False)
        executors, reference, failures = certification_batch(plan)
        records = {side: timed(e, reference, failures)[1] for side, e in executors.items()}
        difference = float(np.abs(records["compiled"].postures - records["numpy"].postures).max())
        walls: dict[str, list[float]] = {side: [] for side in executors}
        for _ in range(args.rounds):
            for side, executor in executors.items():
                walls[side].append(timed(executor, reference, failures)[0])
        medians = {side: statistics.median(w) for side, w in walls.items()}
        cells = []
        for suffix in ("", "-free"):
            a, b = medians[f"compiled{suffix}"], medians[f"numpy{suffix}"]
            cells += [
                f"{a:.2f} {runs_text(walls[f'compiled{suffix}'])}",
                f"{b:.2f} {runs_text(walls[f'numpy{suffix}'])}",
                f"{b / a:.1f}",
            ]
        print(f"| {name} | {len(failures)} | {len(records['compiled'].times)} | "
              + " | ".join(cells) + f" | {difference:.1e} |")  # fmt: skip


if __name__ == "__main__":
    main()
