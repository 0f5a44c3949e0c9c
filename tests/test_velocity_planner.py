"""The planner models the joint velocity limits: F_j, the trajectory, and why none.

An alternate trajectory from t_k to t_{k+1} whose chord
|wrap(theta_{k+1} - theta_k)| / (t_{k+1} - t_k) is above some unlocked joint's
limit is not tolerated (the executor holds a velocity per control period, so
the chord is their mean and some period was above it). On the Section 6 RMMS
task with 0.5 rad/s on every joint (20 steps): F_j with the limit is a strict
subset of F_j without it; every posture the limit removed either has its own
alternate run over the limit, by a chord computed here with atan2 loops, or
lands where the next step's F_j lost it; the trajectory planned without the
limit breaks it after some failures (failure injection's ``velocity`` event),
the one planned with it does not, and its chords keep the limits. At a limit
that leaves no trajectory, "why none" names the velocity limits by joint.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from conftest import hand_ratios

import ftp
from ftp.execution.velocity import run_chord_ratios, within_velocity_limits
from ftp.execution.verification import verify_trajectory
from ftp.planner.sweep import trace_alternate_reference
from ftp.planner.verdict import StepCauses, causes_text

#: [rad/s] on every joint: binds after some failures of the unlimited plan (1.03 x).
LIMIT = 0.5
STEPS = 20


@pytest.fixture(scope="module")
def limited(rmms_task: ftp.Task) -> ftp.PlanningProblem:
    task = replace(rmms_task, steps=STEPS, velocity_limit=np.array([LIMIT]))
    return ftp.PlanningProblem.from_task(task)


@pytest.fixture(scope="module")
def unlimited(limited: ftp.PlanningProblem) -> ftp.PlanningProblem:
    return replace(limited, robot=limited.robot.without_velocity_limits())


@pytest.fixture(scope="module")
def plans(limited: ftp.PlanningProblem, unlimited: ftp.PlanningProblem) -> dict[str, ftp.Plan]:
    return {
        "limited": ftp.solve(limited, refine=False),
        "unlimited": ftp.solve(unlimited, refine=False),
    }


def test_the_run_chord_is_the_executor_law_with_the_locked_joint_left_out() -> None:
    start = np.array([[0.0, 3.0, 0.0], [0.0, 0.0, 0.0]])
    end = np.array([[0.6, -3.0, 0.0], [0.4, 0.0, 5.0]])  # 3 -> -3 wraps to +0.283 rad
    limit = np.array([1.0, 0.2, np.inf])
    ratios = run_chord_ratios(start, end, 0.5, limit)
    expected = hand_ratios(np.array([0.0, 0.5]), np.stack([start[0], end[0]]), limit)[0]
    np.testing.assert_allclose(ratios[0], expected, rtol=1e-12)
    assert ratios[0, 0] == pytest.approx(1.2) and ratios[0, 1] == pytest.approx(
        (2 * np.pi - 6.0) / 0.5 / 0.2
    )
    assert ratios[1, 2] == 0.0  # no limit
    np.testing.assert_array_equal(within_velocity_limits(start, end, 0.5, limit), [False, True])
    locked = np.array([[True, True, False], [False, False, False]])
    np.testing.assert_array_equal(
        within_velocity_limits(start, end, 0.5, limit, locked), [True, True]
    )
    # no finite limit: every run is within, whatever it does
    assert within_velocity_limits(start, 1e3 * end, 1e-3, np.full(3, np.inf)).all()


def test_the_limit_removes_exactly_the_postures_whose_runs_break_it(
    plans: dict[str, ftp.Plan], limited: ftp.PlanningProblem
) -> None:
    with_limit, without = plans["limited"].sets, plans["unlimited"].sets
    n = limited.robot.n
    removed_count = direct = 0
    for k in range(STEPS - 1):
        pre = with_limit[k].preimage
        np.testing.assert_array_equal(pre.postures, without[k].preimage.postures)
        np.testing.assert_array_equal(with_limit[k].in_s, without[k].in_s)
        assert not (with_limit[k].tolerant & ~without[k].tolerant).any()  # a subset
        for j in range(n):
            removed = np.flatnonzero(without[k].tolerant[j] & ~with_limit[k].tolerant[j])
            if not len(removed):
                continue
            removed_count += len(removed)
            locked = np.zeros((len(removed), n), dtype=bool)
            locked[:, j] = True
            ends = trace_alternate_reference(limited, pre.postures[removed], locked, k)
            interval = np.array([limited.times[k], limited.times[k + 1]])
            over = np.array(
                [
                    np.delete(
                        hand_ratios(interval, np.stack([a, b]), limited.robot.velocity_limit)[0], j
                    ).max()
                    > 1.0
                    for a, b in zip(pre.postures[removed], ends.postures, strict=True)
                ]
            )
            np.testing.assert_array_equal(ends.within_velocity, ~over)
            direct += int(over.sum())
            # the others land where the limit took F_j away at the next step
            nxt = with_limit[k + 1]
            value, _ = nxt.preimage.landing_value(
                nxt.tolerance[j], ends.postures[~over], j, limited.spacing
            )
            before, _ = without[k + 1].preimage.landing_value(
                without[k + 1].tolerance[j], ends.postures[~over], j, limited.spacing
            )
            assert np.all((value < 0.5) & (before >= 0.5)), (k, j)
    # not vacuous: the limit removes postures, and some by their own run's chord
    assert removed_count > 100 and direct > 50, (removed_count, direct)


def test_the_plan_with_the_limit_keeps_it_after_every_failure(
    plans: dict[str, ftp.Plan], limited: ftp.PlanningProblem
) -> None:
    unmodelled = plans["unlimited"]
    check = verify_trajectory(limited, unmodelled.times, unmodelled.trajectory)
    assert "velocity" in check.event_kinds  # the unmodelled plan breaks it
    assert check.nominal_event is None
    modelled = plans["limited"]
    assert modelled.found and modelled.trajectory is not None
    assert not np.allclose(modelled.trajectory, unmodelled.trajectory)
    assert hand_ratios(modelled.times, modelled.trajectory, limited.robot.velocity_limit).max() <= 1
    check = verify_trajectory(limited, modelled.times, modelled.trajectory)
    assert check.events == {} and check.all_tolerated
    assert check.velocity is not None and check.velocity.after_failure.max() <= 1.0


def test_why_none_names_the_velocity_limit_by_joint(rmms_task: ftp.Task) -> None:
    task = replace(rmms_task, steps=8, velocity_limit=np.array([0.05]))
    plan = ftp.solve(ftp.PlanningProblem.from_task(task), refine=False)
    assert not plan.found and plan.blocking is not None
    causes = plan.blocking.causes
    assert causes and any(c.alternate_velocity > 0 for c in causes)
    assert all(sum(c.velocity_by_joint.values()) >= c.alternate_velocity for c in causes)
    assert "velocity limit of joint joint" in plan.blocking.message, plan.blocking.message


def test_the_causes_text_shows_the_velocity_limits_only_where_they_bind() -> None:
    cause = StepCauses(
        joint="b",
        step=2,
        samples=10,
        tolerant=0,
        limits=0,
        limits_by_joint={},
        obstacles={},
        self_collision=0,
        singular=0,
        alternate_velocity=6,
        velocity_by_joint={"a": 2, "c": 6},
    )
    text = causes_text([cause], 0.01)
    assert "velocity limit of joint c 60.0%, velocity limit of joint a 20.0%" in text
    assert "a longer duration, or a higher velocity limit of joint c" in text
    assert "velocity" not in causes_text(
        [replace(cause, alternate_velocity=0, velocity_by_joint={})], 0.01
    )
