"""Benchmark: ``CollisionWorld.collisions`` against ``collisions_along`` on executed postures.

Each chosen shipped task is planned once (``certified=False``) and its
trajectory verified (``ftp.execution.verification.verify_trajectory``, the
certification's failure injection) with ``CollisionWorld.collisions``
recorded: the batches the executor checks, its runs flattened run by run.
Those batches are then timed ``--repeats`` times each way, alternating,
on one thread (``FTP_THREADS=1`` is set here); the table gives the medians,
the rows the screen sends to coal's check and its anchors, and checks that
both answers are equal. ``--verify`` also times ``verify_trajectory`` with
the executor's screen and with it replaced by ``collisions`` (medians).

Run (from the repository root)::

    PYTHONPATH=. .venv/bin/python bench/collision_screen.py
    PYTHONPATH=. .venv/bin/python bench/collision_screen.py --only panda_pose --verify
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

os.environ.setdefault("FTP_THREADS", "1")

import numpy as np  # noqa: E402
from common import load_shipped  # noqa: E402

import ftp  # noqa: E402
from ftp.execution.verification import verify_trajectory  # noqa: E402
from ftp.model.collision import CollisionWorld  # noqa: E402

TASKS = ("planar3r_paredis", "panda_pose")


def executed_batches(problem: ftp.PlanningProblem, plan: ftp.Plan) -> list[np.ndarray]:
    """The batches the executor checks while verifying ``plan`` (one call each)."""
    world = problem.robot.world
    batches: list[np.ndarray] = []
    along = world.collisions_along

    def record(q_batch: np.ndarray) -> np.ndarray:
        batches.append(np.array(q_batch))
        return along(q_batch)

    world.collisions_along = record  # type: ignore[method-assign]
    try:
        verify_trajectory(problem, plan.times, plan.trajectory)
    finally:
        del world.collisions_along
    return batches


def verify_seconds(problem: ftp.PlanningProblem, plan: ftp.Plan, screened: bool) -> float:
    """Wall time of one ``verify_trajectory``, with the screen or with ``collisions`` alone."""
    world = problem.robot.world
    if not screened:
        world.collisions_along = world.collisions  # type: ignore[method-assign]
    try:
        start = time.perf_counter()
        verify_trajectory(problem, plan.times, plan.trajectory)
        return time.perf_counter() - start
    finally:
        if not screened:
            del world.collisions_along


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--only", default=",".join(TASKS), help="comma-separated shipped tasks")
    parser.add_argument("--repeats", type=int, default=3, help="timings each way (default 3)")
    parser.add_argument("--verify", action="store_true", help="also time verify_trajectory")
    args = parser.parse_args()
    print(f"load average {os.getloadavg()[0]:.1f} at the start, {os.cpu_count()} CPUs, 1 thread")
    print(
        "| task | postures | collisions s | collisions_along s | us a posture (before / after) "
        "| rows to coal | anchors |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- |")
    verify_rows = []
    for name in [n.strip() for n in args.only.split(",") if n.strip()]:
        problem = ftp.PlanningProblem.from_task(load_shipped(name))
        plan = ftp.solve(problem)
        batches = executed_batches(problem, plan)
        world: CollisionWorld = problem.robot.world
        rows = sum(len(b) for b in batches)
        before, after = [], []
        to_coal = anchors = 0
        for _ in range(args.repeats):
            start = time.perf_counter()
            expected = [world.collisions(b) for b in batches]
            before.append(time.perf_counter() - start)
            start = time.perf_counter()
            got = [world.screen(b) for b in batches]
            after.append(time.perf_counter() - start)
            if any(not np.array_equal(g.collision, e) for g, e in zip(got, expected)):
                raise AssertionError(f"{name}: collisions_along differs from collisions")
            to_coal = sum(g.to_coal for g in got)
            anchors = sum(g.anchors for g in got)
        b, a = statistics.median(before), statistics.median(after)
        print(
            f"| {name} | {rows} | {b:.2f} | {a:.2f} | {b / rows * 1e6:.1f} / {a / rows * 1e6:.1f} "
            f"| {to_coal} ({to_coal / rows:.1%}) | {anchors} ({anchors / rows:.1%}) |"
        )
        if args.verify:
            walls = {True: [], False: []}
            for _ in range(args.repeats):
                for screened in (False, True):
                    walls[screened].append(verify_seconds(problem, plan, screened))
            verify_rows.append(
                f"| {name} | {statistics.median(walls[False]):.2f} | "
                f"{statistics.median(walls[True]):.2f} |"
            )
    if verify_rows:
        print("\n| task | verify s, collisions | verify s, collisions_along |")
        print("| --- | --- | --- |")
        print("\n".join(verify_rows))


if __name__ == "__main__":
    main()
