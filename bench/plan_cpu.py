"""Benchmark: CPU seconds of planning, preimages and the sweep, in this process.

The planar example (3 runs) and planar 4R (2 runs): ``ftp.plan(task,
certified=False)``, then ``compute_preimages`` (the r = 2 meshes for planar
4R) and ``sweep_tolerant_sets``; medians of CPU seconds (user + system),
which vary less with the machine's load than wall times. For another
commit, export its ``ftp/`` (``git archive REF ftp | tar -x -C DIR``) and
run this with ``PYTHONPATH=DIR`` from a directory holding ``tasks/`` and
``robots/``; alternate the two.

Run (from the repository root)::

    PYTHONPATH=. FTP_THREADS=1 .venv/bin/python bench/plan_cpu.py after
"""

from __future__ import annotations

import resource
import statistics
import sys

import ftp
from ftp.planner.sweep import compute_preimages, sweep_tolerant_sets


def cpu_seconds() -> float:
    """User + system CPU time of this process [s]."""
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def main() -> None:
    label = sys.argv[1] if len(sys.argv) > 1 else "this"
    out = []
    for name, repeats in (("planar3r_paredis", 3), ("planar4r", 2)):
        task = ftp.load_task(f"tasks/{name}.toml")
        problem = ftp.PlanningProblem.from_task(task)
        ftp.plan(task, certified=False)  # warm-up: imports, kernels
        plans, preimages, sweeps = [], [], []
        for _ in range(repeats):
            start = cpu_seconds()
            ftp.plan(task, certified=False)
            plans.append(cpu_seconds() - start)
            start = cpu_seconds()
            pres = compute_preimages(problem)
            middle = cpu_seconds()
            sweep_tolerant_sets(problem, pres)
            preimages.append(middle - start)
            sweeps.append(cpu_seconds() - middle)
        runs = ", ".join(f"{t:.2f}" for t in plans)
        out.append(
            f"{name} plan {statistics.median(plans):.2f} ({runs}) "
            f"preimages {statistics.median(preimages):.2f} sweep {statistics.median(sweeps):.2f}"
        )
    print(label, "CPU s |", " | ".join(out), flush=True)


if __name__ == "__main__":
    main()
