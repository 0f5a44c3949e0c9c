"""Benchmark: plan and verify the RMMS task of the paper's Section 6.

Prints, from one run: the planning wall time, the alternate-trajectory steps
evaluated, the cost per step as a ratio to one Pinocchio forward-kinematics-
plus-Jacobian call measured side by side, and the verification wall time
(every joint failing at every planner step, at 150 Hz). Medians over repeats;
the machine is shared and noisy. Targets: plan under 20 s, verify under 30 s.

With ``--baseline`` it also verifies the trajectory plain pseudo-inverse
control makes from a typical start posture, for the side-by-side comparison.

Run: ``.venv/bin/python bench/plan_rmms.py [--repeats 3] [--baseline]``.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np
from common import pinocchio_fk_jacobian_seconds, runs_text

import ftp
from ftp.angles import wrap
from ftp.baselines import pseudo_inverse
from ftp.execution.verification import verify, verify_trajectory

TASK = Path(__file__).resolve().parent.parent / "tasks" / "rmms_circle.toml"


def typical_start(plan: ftp.Plan, robot: ftp.Robot) -> np.ndarray:
    """The posture on the preimage of p(0), within the limits, nearest zero."""
    postures = plan.sets[0].preimage.postures
    inside = robot.within_limits(postures)
    distance = np.linalg.norm(wrap(postures), axis=1)
    distance[~inside] = np.inf
    return postures[int(np.argmin(distance))]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--baseline", action="store_true")
    args = parser.parse_args()
    task = ftp.load_task(TASK)
    robot = task.build_robot()
    plan_walls, verify_walls, plans, checks = [], [], [], []
    for _ in range(args.repeats):
        start = time.perf_counter()
        plans.append(ftp.plan(task, certified=False))
        plan_walls.append(time.perf_counter() - start)
        start = time.perf_counter()
        checks.append(verify(plans[-1]))
        verify_walls.append(time.perf_counter() - start)
    fk = pinocchio_fk_jacobian_seconds(robot)
    plan, check = plans[0], checks[0]
    wall = statistics.median(plan_walls)
    per_step = wall / plan.alternate_steps
    print(
        f"task                          {task.name}  (P = {task.steps}, "
        f"spacing {task.settings.spacing_deg} deg)"
    )
    print(f"candidate found (uncertified) {plan.found}")
    print(f"plan wall time (median of {args.repeats})  {wall:.3f} s   {runs_text(plan_walls)}")
    phases = {k: statistics.median(p.timings[k] for p in plans) for k in plan.timings}
    print("  phases (median)             " + ", ".join(f"{k} {v:.2f} s" for k, v in phases.items()))
    print(f"alternate-trajectory steps    {plan.alternate_steps}")
    print(f"time per step                 {per_step * 1e6:.2f} us")
    print(f"Pinocchio FK + Jacobian call  {fk * 1e6:.2f} us (median)")
    print(f"ratio step / FK+J call        {per_step / fk:.2f}   (whole plan per step)")
    runs = check.tolerated.size + 1
    ticks = len(check.times)
    vwall = statistics.median(verify_walls)
    print(f"verify wall time (median)     {vwall:.3f} s   {runs_text(verify_walls)}")
    print(
        f"  runs x ticks                {runs} x {ticks} at {check.rate_hz:g} Hz "
        f"({vwall / (runs * ticks) * 1e6:.2f} us per posture-tick, "
        f"ratio {vwall / (runs * ticks) / fk:.2f} to FK+J)"
    )
    print(
        f"planned: tolerated            {int(check.tolerated.sum())} of {check.tolerated.size}, "
        f"max position error {check.max_error:.3e} m"
    )
    if args.baseline:
        start_q = typical_start(plan, robot)
        traj = pseudo_inverse(plan.problem, start_q, plan.times)
        base = verify_trajectory(plan.problem, plan.times, traj)
        kinds: dict[str, int] = {}
        for event in base.events.values():
            kinds[event.kind] = kinds.get(event.kind, 0) + 1
        print(f"pseudo-inverse from {np.rad2deg(start_q).round(1)} deg:")
        print(
            f"  tolerated                   {int(base.tolerated.sum())} of {base.tolerated.size}"
            f"  per joint {base.tolerated.sum(axis=1).tolist()}; first events {kinds}"
        )


if __name__ == "__main__":
    main()
