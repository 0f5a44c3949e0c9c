"""Independent check that the planar 3R plan is really fault tolerant.

Nothing from the planner (``ftp.planner``, ``ftp.preimage``, ``ftp.model.kinematics``,
``ftp.execution.resolution``) is used here: the geometry of the arm, its limits and the
obstacle are written out in plain numpy, and only the plan's trajectory and the
task's path evaluation are taken from the package.

For every step ``k`` and every joint ``j`` the joint is locked at its value
``theta_j(t_k)``; the two remaining joints form a non-redundant 2R chain that is
solved in closed form along the rest of the path (from ``t_k`` to the end), on
the IK branch of the posture at ``t_k``. At every sample (the step times plus 4
intermediate samples between consecutive steps) the target must be reachable,
the 2R chain non-singular and on the same branch, all three joints within their
limits and no link in collision with the disc obstacle.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import wrap

# --- the arm, written out independently of the package -------------------------------------
LINK = 1.0
LOWER = np.deg2rad([-100.0, -150.0, -150.0])
UPPER = np.deg2rad([100.0, 150.0, 150.0])
OBSTACLE_CENTER = np.array([0.7, 0.0])
OBSTACLE_RADIUS = 0.2
LINK_RADIUS = 0.01
CLEARANCE = OBSTACLE_RADIUS + LINK_RADIUS  # a link collides when its segment is this close
SIGMA_MIN = 1e-3  # |l1 l2 sin(elbow)| below this counts as singular
SUBSAMPLES = 4  # intermediate samples between consecutive planner steps
START_TOL = 1e-6  # [rad] 2R solution at t_k vs the trajectory posture
IK_TOL = 1e-8  # [m] forward kinematics of the 2R solution vs the target


def link_points(theta: np.ndarray) -> np.ndarray:
    """Joint positions (..., 4, 2): base, elbow 1, elbow 2, tip."""
    phi = np.cumsum(theta, axis=-1)
    steps = LINK * np.stack([np.cos(phi), np.sin(phi)], axis=-1)
    zero = np.zeros(steps.shape[:-2] + (1, 2))
    return np.concatenate([zero, np.cumsum(steps, axis=-2)], axis=-2)


def segment_point_distance(a: np.ndarray, b: np.ndarray, o: np.ndarray) -> np.ndarray:
    """Distance from point ``o`` to the segments ``[a, b]`` (..., 2) -> (...)."""
    ab = b - a
    s = np.clip(np.sum((o - a) * ab, axis=-1) / np.sum(ab * ab, axis=-1), 0.0, 1.0)
    return np.linalg.norm(a + s[..., None] * ab - o, axis=-1)


def link_clearance(theta: np.ndarray) -> np.ndarray:
    """Distance (..., 3) from each link's axis segment to the obstacle centre."""
    pts = link_points(theta)
    return segment_point_distance(pts[..., :-1, :], pts[..., 1:, :], OBSTACLE_CENTER)


def ik_2r(d: np.ndarray, l1: float, l2: float, sign: float):
    """Closed-form 2R inverse kinematics.

    The chain is ``d = l1 R(alpha) e_x + l2 R(alpha + beta) e_x``; returns
    ``(alpha, beta, reachable)`` on the branch ``sign(beta) = sign`` (the cosine
    is clipped when unreachable, and ``reachable`` flags those samples).
    """
    r = np.linalg.norm(d, axis=-1)
    reachable = (r >= abs(l1 - l2)) & (r <= l1 + l2)
    cb = np.clip((r * r - l1 * l1 - l2 * l2) / (2.0 * l1 * l2), -1.0, 1.0)
    beta = sign * np.arccos(cb)
    alpha = np.arctan2(d[..., 1], d[..., 0]) - np.arctan2(l2 * np.sin(beta), l1 + l2 * np.cos(beta))
    return alpha, beta, reachable


class Locked2R:
    """The 2R chain left when joint ``j`` (0-based) is locked at ``c``.

    ``tip = base + l1 R(alpha) e_x + l2 R(alpha + beta) e_x`` with ``(alpha, beta)``
    affine in the two free joints.
    """

    def __init__(self, j: int, c: float):
        self.j, self.c = j, c
        u = np.array([1.0 + np.cos(c), np.sin(c)])  # e_x + R(c) e_x
        self.ulen = float(np.linalg.norm(u))
        self.psi = float(np.arctan2(u[1], u[0]))
        if j == 0:
            self.base = LINK * np.array([np.cos(c), np.sin(c)])
            self.l1, self.l2 = LINK, LINK
        elif j == 1:
            self.base = np.zeros(2)
            self.l1, self.l2 = LINK * self.ulen, LINK
        else:
            self.base = np.zeros(2)
            self.l1, self.l2 = LINK, LINK * self.ulen

    def to_2r(self, theta: np.ndarray) -> tuple[float, float]:
        """Posture (3,) -> (alpha, beta) of the reduced chain."""
        t1, t2, t3 = theta
        c, psi = self.c, self.psi
        if self.j == 0:
            return c + t2, t3
        if self.j == 1:
            return t1 + psi, c + t3 - psi
        return t1, t2 + psi

    def to_joints(self, alpha: np.ndarray, beta: np.ndarray) -> np.ndarray:
        """(alpha, beta) (N,) -> postures (N, 3)."""
        c, psi = self.c, self.psi
        full = np.full_like(alpha, c)
        if self.j == 0:
            cols = (full, alpha - c, beta)
        elif self.j == 1:
            cols = (alpha - psi, full, beta - c + psi)
        else:
            cols = (alpha, beta - psi, full)
        return np.stack(cols, axis=-1)


def check_locked(posture: np.ndarray, j: int, times: np.ndarray, targets: np.ndarray):
    """Lock joint ``j`` (0-based) of ``posture`` and follow ``targets`` with the rest.

    ``posture`` is the arm at ``times[0]``. Returns ``(failures, margins)``:
    the failures as ``(time, reason, value)`` and the worst margins seen.
    """
    posture = np.asarray(posture, dtype=float)
    chain = Locked2R(j, float(posture[j]))
    failures: list[tuple[float, str, float]] = []

    def flag(mask: np.ndarray, reason: str, values: np.ndarray) -> None:
        for i in np.flatnonzero(mask):
            failures.append((float(times[i]), reason, float(values[i])))

    # Branch of the posture at the start.
    alpha0, beta0 = chain.to_2r(posture)
    sin0 = np.sin(beta0)
    sign = 1.0 if sin0 >= 0.0 else -1.0

    d = targets - chain.base
    alpha, beta, reachable = ik_2r(d, chain.l1, chain.l2, sign)
    alpha_o, beta_o, _ = ik_2r(d, chain.l1, chain.l2, -sign)
    theta = chain.to_joints(alpha, beta)

    # The 2R solution at the start must be the trajectory posture.
    start_err = float(np.max(np.abs(wrap(theta[0] - posture))))
    if start_err > START_TOL:
        failures.append((float(times[0]), "start posture not reproduced [rad]", start_err))

    r = np.linalg.norm(d, axis=-1)
    flag(~reachable, "unreachable (distance to 2R base) [m]", r)

    sigma = chain.l1 * chain.l2 * np.abs(np.sin(beta))
    flag(reachable & (sigma < SIGMA_MIN), "singular 2R (sigma)", sigma)

    # Branch continuity: the same-sign solution must stay the closest one to the
    # previous sample's solution, and the elbow sign must not change.
    if len(times) > 1:
        prev = np.stack([alpha[:-1], beta[:-1]], axis=-1)
        same = np.linalg.norm(wrap(np.stack([alpha[1:], beta[1:]], axis=-1) - prev), axis=-1)
        other = np.linalg.norm(wrap(np.stack([alpha_o[1:], beta_o[1:]], axis=-1) - prev), axis=-1)
        flip = np.concatenate([[False], other < same])
        flag(flip, "branch flip (joint step on chosen branch) [rad]", np.r_[0.0, same])
    flag(np.sign(np.sin(beta)) * sign < 0, "elbow sign changed", np.sin(beta))

    # Own forward kinematics must land on the target (sanity of the IK above).
    tip_err = np.linalg.norm(link_points(theta)[:, -1, :] - targets, axis=-1)
    flag(reachable & (tip_err > IK_TOL), "IK tip error [m]", tip_err)

    wrapped = wrap(theta)
    for q in range(3):
        below = LOWER[q] - wrapped[:, q]
        above = wrapped[:, q] - UPPER[q]
        flag(below > 0.0, f"joint {q + 1} below lower limit [rad]", below)
        flag(above > 0.0, f"joint {q + 1} above upper limit [rad]", above)

    clearance = link_clearance(theta)
    for q in range(3):
        flag(clearance[:, q] <= CLEARANCE, f"link {q + 1} collides (distance) [m]", clearance[:, q])

    margins = {
        "min_clearance": float(clearance.min()),
        "min_sigma": float(sigma.min()),
        "min_limit_margin": float(np.min(np.minimum(wrapped - LOWER, UPPER - wrapped))),
        "min_reach_margin": float(
            np.min(np.minimum(r - abs(chain.l1 - chain.l2), chain.l1 + chain.l2 - r))
        ),
    }
    return failures, margins


def dense_times(times: np.ndarray) -> np.ndarray:
    """Step times with ``SUBSAMPLES`` equally spaced samples between consecutive steps."""
    per = SUBSAMPLES + 1
    frac = np.arange((len(times) - 1) * per + 1) / per
    return np.interp(frac, np.arange(len(times)), times)


def test_planar_plan_is_fault_tolerant_independent_check(planar_task, planar_plan):
    assert planar_plan.found
    traj = np.asarray(planar_plan.trajectory, dtype=float)
    times = np.asarray(planar_plan.times, dtype=float)
    assert traj.shape == (200, 3)
    assert len(times) == 200
    assert times[-1] == pytest.approx(10.0)

    dense = dense_times(times)
    targets = np.asarray(planar_task.path.position(dense), dtype=float)[:, :2]
    per = SUBSAMPLES + 1

    # The trajectory itself must follow the path, within limits and collision free.
    tips = link_points(traj)[:, -1, :]
    assert np.max(np.linalg.norm(tips - targets[::per], axis=-1)) < 1e-6
    wrapped = wrap(traj)
    assert np.all((wrapped >= LOWER) & (wrapped <= UPPER))
    assert np.all(link_clearance(traj) > CLEARANCE)

    failures = []
    worst = {}
    for k in range(len(times)):
        for j in range(3):
            fails, margins = check_locked(traj[k], j, dense[k * per :], targets[k * per :])
            failures += [(k, j + 1, t, reason, value) for t, reason, value in fails]
            for name, value in margins.items():
                if name not in worst or value < worst[name][0]:
                    worst[name] = (value, k, j + 1)

    summary = ", ".join(f"{n}={v:.4g} (k={k}, j={j})" for n, (v, k, j) in worst.items())
    lines = [f"k={k} j={j} t={t:.4f} {reason}: {value:.6g}" for k, j, t, reason, value in failures]
    assert not failures, f"{len(failures)} failing samples; worst margins: {summary}\n" + "\n".join(
        lines[:20]
    )


def _posture_with_theta1(theta1: float, target: np.ndarray, sign: float) -> np.ndarray:
    """A posture with the given theta1 whose tip is at ``target`` (own 2R IK)."""
    chain = Locked2R(0, theta1)
    alpha, beta, reachable = ik_2r(target[None, :] - chain.base, 1.0, 1.0, sign)
    assert reachable[0]
    return chain.to_joints(alpha, beta)[0]


def test_independent_checker_is_not_vacuous(planar_task, planar_plan):
    times = dense_times(np.asarray(planar_plan.times, dtype=float))
    targets = np.asarray(planar_task.path.position(times), dtype=float)[:, :2]

    # Joint 1 locked at 0 deg: link 1 runs through the obstacle at (0.7, 0).
    posture = _posture_with_theta1(0.0, targets[0], 1.0)
    assert np.linalg.norm(link_points(posture)[-1] - targets[0]) < 1e-9
    fails, margins = check_locked(posture, 0, times, targets)
    reasons = {reason for _, reason, _ in fails}
    assert "link 1 collides (distance) [m]" in reasons
    assert margins["min_clearance"] == pytest.approx(0.0, abs=1e-12)

    # Joint 2 locked at 150 deg: |u| = 2 cos 75 deg ~ 0.52, so the reduced workspace is
    # the annulus 0.48 <= r <= 1.52 and the path (at r ~ 2 from the base) is unreachable.
    traj = np.asarray(planar_plan.trajectory, dtype=float)
    posture = traj[0].copy()
    posture[1] = np.deg2rad(150.0)
    fails, _ = check_locked(posture, 1, times, targets)
    reasons = {reason for _, reason, _ in fails}
    assert "unreachable (distance to 2R base) [m]" in reasons
    assert any(t == times[0] and r.startswith("unreachable") for t, r, _ in fails)

    # Joint 1 locked beyond its limit is reported as a limit violation.
    posture = traj[0].copy()
    posture[0] = np.deg2rad(-110.0)
    fails, _ = check_locked(posture, 0, times[:1], targets[:1])
    assert "joint 1 below lower limit [rad]" in {reason for _, reason, _ in fails}

    # A sanity case that passes: the planned posture at the last step (nothing left to do).
    fails, _ = check_locked(traj[-1], 0, times[-1:], targets[-1:])
    assert not fails
