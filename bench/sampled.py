"""Benchmark: the sampled method's cost against N (postures per step) and r.

Plans and certifies the shipped position tasks (``tasks/ur5_xyz.toml``, r = 3;
``tasks/panda_xyz.toml``, r = 4) at several N, and prints per run: the verdict,
the alternate-trajectory steps traced (n N P^2 / 2 at most), the time of the
preimages, of the tolerant sets and of certification, and the total. The machine
is shared: times are wall times of one run each.

Run: ``FTP_THREADS=1 .venv/bin/python bench/sampled.py [--samples 60 120 240]``.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from pathlib import Path

import ftp
from ftp.pipeline import build_problem, run

TASKS = Path(__file__).resolve().parent.parent / "tasks"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, nargs="+", default=[60, 120, 240])
    parser.add_argument("--tasks", nargs="+", default=["ur5_xyz", "panda_xyz"])
    args = parser.parse_args()
    print("task        r    N  verdict     alt. steps  preimages  sets  certify  total [s]")
    for name in args.tasks:
        for samples in args.samples:
            task = ftp.load_task(TASKS / f"{name}.toml")
            task = replace(task, settings=task.settings.updated(samples=samples))
            clock = time.perf_counter()
            problem = build_problem(task)
            plan = run(problem).plan
            total = time.perf_counter() - clock
            verdict = "certified" if plan.certified else "none" if not plan.found else "not cert."
            t = plan.timings
            certify_s = total - sum(t.values())
            print(
                f"{name:10s} {problem.robot.r:2d} {samples:4d}  {verdict:10s}"
                f" {plan.alternate_steps:10d}"
                f"  {t.get('preimages', 0):9.1f} {t.get('tolerant_sets', 0):5.1f} {certify_s:8.1f}"
                f" {total:6.1f}"
            )


if __name__ == "__main__":
    main()
