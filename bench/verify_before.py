"""Benchmark: ``ftp.verify`` of one plan, this worktree against a git commit, interleaved.

Each chosen shipped task is planned once (this worktree, ``certified=False``)
and its trajectory saved; then, ``--rounds`` times, a subprocess of this
worktree and one of the commit REF (its ``ftp/`` exported with ``git
archive`` into a temporary directory, imported ahead of the editable install
through ``PYTHONPATH``) each verify that same trajectory ``--repeats`` times
after one untimed warm-up (imports, kernels), and report the wall times and
their CPU time. The two sides alternate, so that a change in the machine's
load hits both; the table gives medians of all runs (wall and CPU [s]) and
the load average at the start. ``FTP_THREADS`` is passed through.

Run (from the repository root)::

    PYTHONPATH=. .venv/bin/python bench/verify_before.py --before main
    PYTHONPATH=. .venv/bin/python bench/verify_before.py --before main --only panda_pose
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from common import load_shipped, run_json_worker, subprocess_env
from first_run import export_commit

import ftp

TASKS = ("planar3r_paredis", "panda_pose")


def worker(name: str, plan_file: Path, repeats: int) -> None:
    """Verify the saved trajectory ``repeats`` times; print one JSON line."""
    from ftp.execution.verification import verify_trajectory

    task = load_shipped(name)
    data = np.load(plan_file)
    problem = ftp.PlanningProblem.from_task(task)
    verify_trajectory(problem, data["times"], data["trajectory"])  # warm-up
    wall, cpu = [], []
    for _ in range(repeats):
        w, c = time.perf_counter(), time.process_time()
        v = verify_trajectory(problem, data["times"], data["trajectory"])
        wall.append(time.perf_counter() - w)
        cpu.append(time.process_time() - c)
    print(json.dumps({"wall": wall, "cpu": cpu, "tolerated": int(v.tolerated.sum())}))


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--before", metavar="REF", default="main", help="git commit to compare")
    parser.add_argument("--only", default=",".join(TASKS), help="comma-separated shipped tasks")
    parser.add_argument("--rounds", type=int, default=3, help="alternations (default 3)")
    parser.add_argument("--repeats", type=int, default=2, help="runs per subprocess (default 2)")
    parser.add_argument("--worker", nargs=2, metavar=("TASK", "NPZ"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        worker(args.worker[0], Path(args.worker[1]), args.repeats)
        return
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        (tmp / "before").mkdir()
        before = export_commit(args.before, tmp / "before")
        print(f"load average {os.getloadavg()[0]:.1f} at the start, {os.cpu_count()} CPUs")
        print("| task | side | verify wall s (median) | CPU s (median) | runs (wall) |")
        print("| --- | --- | --- | --- | --- |")
        for name in [n.strip() for n in args.only.split(",") if n.strip()]:
            plan = ftp.plan(load_shipped(name), certified=False)
            plan_file = tmp / f"{name}.npz"
            np.savez(plan_file, times=plan.times, trajectory=plan.trajectory)
            argv = [sys.executable, __file__, "--worker", name, str(plan_file)]
            argv += ["--repeats", str(args.repeats)]
            runs: dict[str, dict[str, list[float]]] = {}
            for _ in range(args.rounds):
                for side, env in (
                    ("this worktree", subprocess_env()),
                    (f"before ({args.before})", subprocess_env(PYTHONPATH=str(before))),
                ):
                    result = run_json_worker(argv, env)
                    got = runs.setdefault(side, {"wall": [], "cpu": []})
                    got["wall"] += result["wall"]
                    got["cpu"] += result["cpu"]
            for side, got in runs.items():
                print(
                    f"| {name} | {side} | {statistics.median(got['wall']):.2f} | "
                    f"{statistics.median(got['cpu']):.2f} | "
                    + ", ".join(f"{w:.2f}" for w in got["wall"])
                    + " |"
                )


if __name__ == "__main__":
    main()
