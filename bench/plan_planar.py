"""Benchmark: plan the demo task and compare the cost per alternate-trajectory
step with one Pinocchio forward-kinematics-plus-Jacobian call, measured side by
side in the same run (medians over repeats; the machine is shared and noisy).

Run: ``.venv/bin/python bench/plan_planar.py [--repeats 3]``.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from common import pinocchio_fk_jacobian_seconds

import ftp

TASK = Path(__file__).resolve().parent.parent / "tasks" / "planar3r_paredis.toml"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    task = ftp.load_task(TASK)
    robot = task.build_robot()
    walls, plans = [], []
    for _ in range(args.repeats):
        start = time.perf_counter()
        plans.append(ftp.plan(task, certified=False))
        walls.append(time.perf_counter() - start)
    fk = pinocchio_fk_jacobian_seconds(robot)
    wall = statistics.median(walls)
    plan = plans[0]
    per_step = wall / plan.alternate_steps
    print(
        f"task                          {task.name}  (P = {task.steps}, "
        f"spacing {task.settings.spacing_deg} deg)"
    )
    print(f"candidate found (uncertified) {plan.found}")
    print(
        f"plan wall time (median of {args.repeats})  {wall:.3f} s   "
        f"[runs: {', '.join(f'{w:.2f}' for w in walls)}]"
    )
    phases = {k: statistics.median(p.timings[k] for p in plans) for k in plan.timings}
    print("  phases (median)             " + ", ".join(f"{k} {v:.2f} s" for k, v in phases.items()))
    print(f"alternate-trajectory steps    {plan.alternate_steps}")
    print(f"time per step                 {per_step * 1e6:.2f} us")
    print(f"Pinocchio FK + Jacobian call  {fk * 1e6:.2f} us (median)")
    sweep = phases["tolerant_sets"] / plan.alternate_steps
    print(f"ratio step / FK+J call        {per_step / fk:.2f}   (whole plan per step)")
    print(
        f"ratio sweep step / FK+J call  {sweep / fk:.2f}   (Part 1 sweep alone, "
        f"{sweep * 1e6:.2f} us per step)"
    )


if __name__ == "__main__":
    main()
