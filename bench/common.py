"""Shared measurements of the benchmarks."""

from __future__ import annotations

import statistics
import time

import numpy as np
import pinocchio as pin

import ftp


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
