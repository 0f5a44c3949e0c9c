"""Benchmark: ``ftp sweep`` on 1 and on 2 local Dask workers, side by side.

One sweep of the planar 3R task (``tasks/planar3r_paredis.toml``) at P = 20
and 4° spacing over eight values of joint 3's upper limit and the obstacle's
x (about half the points fault tolerant, the rest best effort), run as the
``ftp sweep`` command in a fresh output directory each time, alternating
1 and 2 workers, ``--repeats`` times each. It prints every run, the medians,
the speed-up (median with 1 worker / median with 2) and the wall time per
point; the cluster's start-up (worker processes importing ftp and loading the
numba cache) is part of every run, as a user sees it.

Run (from the repository root)::

    PYTHONPATH=. .venv/bin/python bench/sweep_workers.py --repeats 3
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from common import REPO, runs_text

SWEEP = """task = "{task}"
[set]
"task.steps" = 20
"planner.spacing_deg" = 4.0
[[vary]]
field = "limits.upper.2"
values = [150, 120, 90, 40]
[[vary]]
field = "obstacles.0.center.0"
values = [0.7, 0.6]
"""
POINTS = 8


def run(sweep: Path, out: Path, workers: int) -> float:
    """Wall time of one ``ftp sweep`` command [s]."""
    command = [sys.executable, "-m", "ftp.cli", "sweep", str(sweep), "--out", str(out)]
    command += ["--workers", str(workers), "-q"]
    start = time.perf_counter()
    subprocess.run(command, check=True, cwd=REPO, capture_output=True)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="ftp-bench-sweep-") as tmp:
        sweep = Path(tmp) / "sweep.toml"
        sweep.write_text(SWEEP.format(task=(REPO / "tasks" / "planar3r_paredis.toml").as_posix()))
        run(sweep, Path(tmp) / "warm", 1)  # numba's cache and the self pairs, once
        times: dict[int, list[float]] = {1: [], 2: []}
        for k in range(args.repeats):
            for workers in (1, 2):
                times[workers].append(run(sweep, Path(tmp) / f"out-{workers}-{k}", workers))
    one, two = (statistics.median(times[w]) for w in (1, 2))
    print(f"ftp sweep, {POINTS} planar 3R points (P = 20, 4 deg), {args.repeats} runs each")
    print(f"1 worker : median {one:.1f} s, {one / POINTS:.2f} s a point {runs_text(times[1])}")
    print(f"2 workers: median {two:.1f} s, {two / POINTS:.2f} s a point {runs_text(times[2])}")
    print(f"speed-up 1 -> 2 workers: x{one / two:.2f}")


if __name__ == "__main__":
    main()
