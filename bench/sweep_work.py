"""Benchmark: the work the planner leaves out, and what it saves.

Four measurements, each side by side in one run:

1. **The sweep's pruning** (``ftp/planner/sweep.py``: no alternate trajectory
   for a (sample, joint) outside S or whose next tolerant set is empty): for
   each ``--tasks`` task planned once (``certified=False``), the alternate
   trajectories traced (``Plan.alternate_steps``) against the n N_k summed
   over the steps k < P - 1 that tracing every one would take.
2. **The visual meshes parsed on first use** (``ftp/model/example.py``):
   in fresh interpreters, the modules imported first,
   ``ftp.load_example_robot("panda", ...)`` against example-robot-data's own
   ``robots_loader.loader("panda")`` (which parses the visual meshes too),
   and the first ``robot.visual_model`` after the former; medians of
   ``--repeats``.
3. **OpenMP threads waiting passively** (``import ftp`` sets
   ``OMP_WAIT_POLICY=PASSIVE``): the planar example planned in fresh
   interpreters with ``OMP_WAIT_POLICY=ACTIVE`` and ``PASSIVE``, interleaved,
   ``--repeats`` times: the medians of the tolerant-set phase and of the
   alternate-trajectory kernel's calls summed.
4. **The collision screen's levels** (``ftp/model/collision.py``: blocks of
   32, 16, 8, 4, 2, 1 rows): ``panda_pose``'s certification runs (three
   failure instants per step) checked with those levels and with the
   quartering ones used before (32, 8, 1), interleaved, ``--repeats`` times:
   anchors checked, the screen's time, and whether the verdicts are equal.

Run (from the repository root)::

    PYTHONPATH=. .venv/bin/python bench/sweep_work.py
    PYTHONPATH=. .venv/bin/python bench/sweep_work.py --repeats 5 --tasks planar3r_paredis
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time

from common import load_shipped, machine, run_json_worker, runs_text, subprocess_env, task_file

import ftp

LOAD_WORKER = """
import json, sys, time
if sys.argv[1] == "loader":
    from example_robot_data import robots_loader
    start = time.perf_counter()
    robots_loader.loader("panda")
    print(json.dumps({"load_s": time.perf_counter() - start}))
else:
    import ftp
    from ftp.model.loaders import load_example_robot
    start = time.perf_counter()
    robot = load_example_robot("panda", "panda_hand_tcp", space="pose")
    loaded = time.perf_counter()
    robot.visual_model
    print(json.dumps({"load_s": loaded - start, "visual_s": time.perf_counter() - loaded}))
"""

OPENMP_WORKER = """
import json, sys, time
import ftp, ftp.kernels as kernels
from ftp.planner import sweep
spent = [0.0]
original = kernels.run_rows
def timed(kernel, rows, *arrays, **options):
    start = time.perf_counter()
    original(kernel, rows, *arrays, **options)
    if kernel is kernels.alternate_kernel:
        spent[0] += time.perf_counter() - start
kernels.run_rows = timed
plan = ftp.plan(ftp.load_task(sys.argv[1]), certified=False)
print(json.dumps({"tolerant_sets_s": plan.timings["tolerant_sets"], "alternates_s": spent[0]}))
"""


def pruning(name: str) -> dict[str, float]:
    """Alternate trajectories traced against all of them, for one shipped task."""
    start = time.perf_counter()
    plan = ftp.plan(load_shipped(name), certified=False)
    wall = time.perf_counter() - start
    n = plan.problem.robot.n
    everything = sum(n * s.preimage.size for s in plan.sets[:-1])
    return {"traced": plan.alternate_steps, "all": everything, "plan_s": wall}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--tasks", default="planar3r_paredis,panda_pose")
    args = parser.parse_args()
    print(f"machine: {json.dumps(machine())}; load {os.getloadavg()[0]:.1f}")

    print("\n| task | alternate trajectories traced | all of them | fraction | plan [s] |")
    print("| --- | --- | --- | --- | --- |")
    for name in args.tasks.split(","):
        row = pruning(name)
        print(
            f"| {name} | {row['traced']:,} | {row['all']:,} | "
            f"{row['traced'] / row['all']:.2f} | {row['plan_s']:.2f} |"
        )

    loads: dict[str, list[float]] = {"loader": [], "ftp": [], "visual": []}
    for _ in range(args.repeats):
        loads["loader"].append(
            run_json_worker([sys.executable, "-c", LOAD_WORKER, "loader"])["load_s"]
        )
        lazy = run_json_worker([sys.executable, "-c", LOAD_WORKER, "ftp"])
        loads["ftp"].append(lazy["load_s"])
        loads["visual"].append(lazy["visual_s"])
    print("\n| Panda, fresh interpreter | median [s] | runs |")
    print("| --- | --- | --- |")
    for key, label in (
        ("loader", "example-robot-data's loader (visual meshes included)"),
        ("ftp", "ftp.load_example_robot (collision geometry only)"),
        ("visual", "its visual_model on first use"),
    ):
        print(f"| {label} | {statistics.median(loads[key]):.3f} | {runs_text(loads[key])} |")

    task = str(task_file("planar3r_paredis"))
    waits: dict[str, list[dict[str, float]]] = {"ACTIVE": [], "PASSIVE": []}
    for _ in range(args.repeats):
        for policy in waits:
            env = subprocess_env(OMP_WAIT_POLICY=policy)
            waits[policy].append(
                run_json_worker([sys.executable, "-c", OPENMP_WORKER, task], env=env)
            )
    print("\n| planar example, OMP_WAIT_POLICY | tolerant sets [s] | alternate kernel [s] |")
    print("| --- | --- | --- |")
    for policy, rows in waits.items():
        phase = [r["tolerant_sets_s"] for r in rows]
        kernel = [r["alternates_s"] for r in rows]
        print(
            f"| {policy} | {statistics.median(phase):.2f} ({runs_text(phase)}) | "
            f"{statistics.median(kernel):.2f} ({runs_text(kernel)}) |"
        )
    screen_levels(args.repeats)
    print(f"\nload {os.getloadavg()[0]:.1f} at the end")


def screen_levels(repeats: int) -> None:
    """Anchors and time of the screen on panda_pose's certification runs, both level lists."""
    import numpy as np

    from ftp.certification import certification_instants
    from ftp.execution.verification import verify_trajectory
    from ftp.model import collision

    plan = ftp.plan(load_shipped("panda_pose"), certified=False)
    problem = plan.problem
    instants = certification_instants(problem.times, 3)
    halvings = collision._halvings  # noqa: SLF001
    lists = {"32, 16, 8, 4, 2, 1": halvings, "32, 8, 1": lambda stride: [stride, stride // 4, 1]}
    original = collision.CollisionWorld.screen
    found: dict[str, list[tuple[int, float]]] = {name: [] for name in lists}
    answers: dict[str, tuple[np.ndarray, tuple[str, ...]]] = {}

    def run(name: str) -> None:
        spent = [0, 0.0]

        def screen(self, q_batch, *args, **kwargs):  # type: ignore[no-untyped-def]
            start = time.perf_counter()
            result = original(self, q_batch, *args, **kwargs)
            spent[0] += result.anchors
            spent[1] += time.perf_counter() - start
            return result

        collision._halvings = lists[name]  # type: ignore[assignment]  # noqa: SLF001
        collision.CollisionWorld.screen = screen  # type: ignore[method-assign]
        try:
            check = verify_trajectory(problem, plan.times, plan.trajectory, instants, None, None)
        finally:
            collision._halvings = halvings  # noqa: SLF001
            collision.CollisionWorld.screen = original  # type: ignore[method-assign]
        found[name].append((spent[0], spent[1]))
        answers[name] = (check.tolerated, tuple(check.event_lines(5)))

    run("32, 8, 1")  # (the hull world and its pool built before the timing)
    found["32, 8, 1"].clear()
    for _ in range(repeats):
        for name in lists:
            run(name)
    (tolerated_a, lines_a), (tolerated_b, lines_b) = answers.values()
    equal = np.array_equal(tolerated_a, tolerated_b) and lines_a == lines_b
    print("\n| panda_pose certification, screen levels | anchors | screen [s] |")
    print("| --- | --- | --- |")
    for name, rows in found.items():
        times = [t for _, t in rows]
        print(f"| {name} | {rows[0][0]:,} | {statistics.median(times):.2f} ({runs_text(times)}) |")
    print(f"verdicts and first events equal: {equal}")


if __name__ == "__main__":
    main()
