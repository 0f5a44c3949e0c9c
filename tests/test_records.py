"""The executor's records reduced by compiled kernels (issue 25) against the numpy code before.

``AfterFailure``'s per-run numbers (:func:`ftp.execution.after_failure.run_numbers`),
the first offending events of all runs at once
(:func:`ftp.execution.events.first_events`) and the velocity and acceleration
maxima (:func:`ftp.execution.maxima.run_maxima`) were full-array numpy passes;
the numpy code is kept here, as it was, as the oracle (``oracle_*``). Every
number must be equal, bit for bit (NaN where the oracle has NaN): on executed
runs of a small planar task with limits tight enough that every kind of
event occurs, on hand-made records (events at the first and the last tick,
NaN postures, a run that never locks, locks at the first and the last tick, a
temporary lock, ties between kinds at one tick) and on records hypothesis
draws. The norms sum their squares in numpy's pairwise order
(:func:`ftp.kernels.records.numpy_sum`), checked against ``np.add.reduce``
for 0 to 1,025 values.
"""

from __future__ import annotations

import functools
from dataclasses import replace

import numba as nb
import numpy as np
import pytest
from conftest import SHIPPED
from hypothesis import given, settings
from hypothesis import strategies as st

import ftp
from ftp.execution.acceleration import (
    AccelerationMaxima,
    acceleration_detail,
    acceleration_ratios,
    held_accelerations,
    lock_steps,
    step_ticks,
)
from ftp.execution.after_failure import AfterFailure, run_numbers
from ftp.execution.control import Execution, Executor, Failure, JointReference
from ftp.execution.events import Event, first_event, first_events, limits_detail
from ftp.execution.maxima import run_maxima
from ftp.execution.resolution import DampedLeastSquares
from ftp.execution.velocity import (
    VelocityMaxima,
    chord_velocities,
    velocity_detail,
    velocity_ratios,
)
from ftp.kernels.records import numpy_sum
from ftp.model.robot import Robot

TOLERANCE = 1e-3  # [m] the hand records' position tolerance
MARGIN = 0.05  # [m/rad] their singularity margin


# --- the numpy code before the kernels: the oracle ------------------------------------------


def _suffix_min(values: np.ndarray) -> np.ndarray:
    out = np.full((values.shape[0], values.shape[1] + 1), np.inf)
    out[:, :-1] = np.minimum.accumulate(values[:, ::-1], axis=1)[:, ::-1]
    return out


def oracle_run_numbers(run: Execution, robot: Robot) -> dict[str, np.ndarray | float]:
    """``AfterFailure.of``'s numbers but the clearances, as numpy computed them."""
    q = run.postures
    batch, count, _ = q.shape
    locked = np.any(run.locked, axis=2)
    lock_tick = np.where(locked.any(axis=1), np.argmax(locked, axis=1), count)
    rows = np.arange(batch)
    at = np.clip(lock_tick, 0, max(count - 2, 0))
    rate = 1.0 / np.diff(run.times)[at, None]
    jump = np.linalg.norm((q[rows, at + 1] - q[rows, at]) - (q[0, at + 1] - q[0, at]), axis=1)
    jump = jump * rate[:, 0]
    jump[(lock_tick == count - 1) | (count < 2)] = 0.0
    tail = np.zeros((batch, count + 1))
    lengths = np.linalg.norm(np.diff(q, axis=1), axis=2)
    tail[:, : count - 1] = np.cumsum(lengths[:, ::-1], axis=1)[:, ::-1]
    extra = tail[rows, lock_tick] - tail[0, lock_tick]
    never = lock_tick >= count
    jump[never] = 0.0
    extra[never] = 0.0
    limit = np.minimum(q - robot.lower, robot.upper - q).min(axis=2)
    return {
        "lock_tick": lock_tick,
        "velocity_jump": jump,
        "extra_path": extra,
        "sigma_min": _suffix_min(run.sigma_min)[rows, lock_tick],
        "limit_distance": _suffix_min(limit)[rows, lock_tick],
        "nominal_sigma_min": float(run.sigma_min[0].min()),
        "nominal_limit_distance": float(limit[0].min()),
    }


def oracle_first_event(
    run: Execution, b: int, tolerance: float, sigma_min: float, robot: Robot
) -> Event | None:
    """``first_event`` as it was: every check over the whole run, then the earliest."""
    ratios = velocity_ratios(run.times, run.postures[b], robot.velocity_limit)
    too_fast = np.append(ratios.max(axis=1, initial=0.0) > 1.0, False)
    checks = {
        "tracking": run.position_error[b] > tolerance,
        "joint_limit": ~run.within_limits[b],
        "collision": run.collision[b],
        "singularity": run.sigma_min[b] < sigma_min,
        "velocity": too_fast,
    }
    if np.isfinite(robot.acceleration_limit).any():
        accelerating = acceleration_ratios(run.times, run.postures[b], robot.acceleration_limit)
        accelerating[step_ticks(run.locked[b])] = 0.0
        over = accelerating.max(axis=1, initial=0.0) > 1.0
        checks["acceleration"] = np.concatenate([[False], over, [False]])[: len(run.times)]
    first = {kind: int(np.argmax(bad)) for kind, bad in checks.items() if bad.any()}
    if not first:
        return None
    kind = min(first, key=lambda k: first[k])
    tick = first[kind]
    t = float(run.times[tick])
    if kind == "tracking":
        detail = f"position error {run.position_error[b, tick]:.3g} m > {tolerance:g} m"
    elif kind == "joint_limit":
        detail = limits_detail(run.postures[b, tick], robot.lower, robot.upper, robot.joint_names)
    elif kind == "collision":
        detail = "a link touches an obstacle"
    elif kind == "velocity":
        velocities = chord_velocities(run.times[tick : tick + 2], run.postures[b, tick : tick + 2])
        detail = velocity_detail(ratios[tick], velocities[0], robot.joint_names)
    elif kind == "acceleration":
        around = held_accelerations(
            run.times[tick - 1 : tick + 2], run.postures[b, tick - 1 : tick + 2]
        )
        detail = acceleration_detail(accelerating[tick - 1], around[0], robot.joint_names)
    else:
        detail = f"sigma_min {run.sigma_min[b, tick]:.3g} < {sigma_min:g} (singular)"
    return Event(t, kind, detail)


def oracle_velocity_maxima(run: Execution, limit: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``VelocityMaxima.of``'s nominal and after-failure maxima, as numpy computed them."""
    nominal = velocity_ratios(run.times, run.postures[0], limit).max(axis=0, initial=0.0)
    after = np.zeros(len(limit))
    for start in range(1, run.postures.shape[0], 64):
        chunk = list(range(start, min(start + 64, run.postures.shape[0])))
        ratios = velocity_ratios(run.times, run.postures[chunk], limit)
        failed = np.asarray(run.locked[chunk, :-1].any(axis=2))
        ratios = np.where(failed[:, :, None], ratios, 0.0)
        after = np.maximum(after, ratios.max(axis=(0, 1), initial=0.0))
    return nominal, after


def oracle_acceleration_maxima(
    run: Execution, limit: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``AccelerationMaxima.of``'s nominal, after-failure and lock-step maxima, as numpy did."""
    nominal = acceleration_ratios(run.times, run.postures[0], limit).max(axis=0, initial=0.0)
    after, steps = np.zeros(len(limit)), np.zeros(len(limit))
    for start in range(1, run.postures.shape[0], 64):
        chunk = list(range(start, min(start + 64, run.postures.shape[0])))
        ratios = acceleration_ratios(run.times, run.postures[chunk], limit)
        locked = np.asarray(run.locked[chunk])
        failed = locked[:, 1:-1].any(axis=2) & ~step_ticks(locked)
        ratios = np.where(failed[:, :, None], ratios, 0.0)
        after = np.maximum(after, ratios.max(axis=(0, 1), initial=0.0))
        jumps = lock_steps(run.times, run.postures[chunk], locked)
        steps = np.maximum(steps, jumps.max(axis=0, initial=0.0))
    return nominal, after, steps


# --- the comparisons ------------------------------------------------------------------------


def check_record(run: Execution, robot: Robot, tolerance: float, margin: float) -> list[Event]:
    """Every fast path against its oracle on ``run``; returns the events (for non-vacuity)."""
    numbers = run_numbers(run, robot)
    oracle = oracle_run_numbers(run, robot)
    for key in ("lock_tick", "velocity_jump", "extra_path", "sigma_min", "limit_distance"):
        np.testing.assert_array_equal(getattr(numbers, key), oracle[key], err_msg=key)
    events = first_events(run, tolerance, margin, robot)
    expected = [oracle_first_event(run, b, tolerance, margin, robot) for b in range(len(events))]
    assert events == expected
    assert [first_event(run, b, tolerance, margin, robot) for b in range(len(events))] == expected
    velocity = VelocityMaxima.of(run, robot.velocity_limit)
    for got, want in zip(
        (velocity.nominal, velocity.after_failure),
        oracle_velocity_maxima(run, robot.velocity_limit),
        strict=True,
    ):
        np.testing.assert_array_equal(got, want)
    acceleration = AccelerationMaxima.of(run, robot.acceleration_limit)
    for got, want in zip(
        (acceleration.nominal, acceleration.after_failure, acceleration.step_at_lock),
        oracle_acceleration_maxima(run, robot.acceleration_limit),
        strict=True,
    ):
        np.testing.assert_array_equal(got, want)
    both = run_maxima(run, robot.velocity_limit, robot.acceleration_limit)
    np.testing.assert_array_equal(
        VelocityMaxima.of(run, robot.velocity_limit, maxima=both).after_failure,
        velocity.after_failure,
    )
    np.testing.assert_array_equal(
        AccelerationMaxima.of(run, robot.acceleration_limit, maxima=both).step_at_lock,
        acceleration.step_at_lock,
    )
    return [e for e in events if e is not None]


@functools.cache
def planar_robot_with(velocity_deg_s: float = np.inf, acceleration_deg_s2: float = np.inf) -> Robot:
    """The planar 3R arm (robots/planar3r.urdf, limits +-170 deg), motion limits, no obstacle."""
    task = ftp.load_task(SHIPPED)
    arm = ftp.PlanningProblem.from_task(task).robot
    return Robot(
        arm.arm,
        arm.space,
        lower=arm.lower,
        upper=arm.upper,
        velocity_limit=np.deg2rad(velocity_deg_s),
        acceleration_limit=np.deg2rad(acceleration_deg_s2),
    )


def hand_record(rng: np.random.Generator, count: int = 40) -> Execution:
    """Runs of the planar 3R arm, each with one of the cases the kernels must get right.

    Row 0 is the nominal run (a random walk); the others copy it up to their
    lock and walk on from there: locked at the first tick, at the last tick,
    never, from the middle, temporarily, with NaN postures after or before
    the lock, with a NaN singular value, with offences at the first and the
    last tick and several kinds at one tick.
    """
    n = 3
    times = np.cumsum(np.r_[0.0, rng.uniform(0.02, 0.04, count - 1)])  # uneven periods
    nominal = np.cumsum(rng.normal(0.0, 0.05, (count, n)), axis=0)
    cases = 16
    postures = np.repeat(nominal[None], cases, axis=0)
    locked = np.zeros((cases, count, n), dtype=bool)
    locks = {1: 0, 2: count - 1, 3: None, 4: count // 2, 5: 5, 6: 7, 7: 3, 8: 1, 9: count - 2}
    for b, tick in locks.items():
        if tick is not None:
            locked[b, tick:, b % n] = True
            postures[b, tick:] += np.cumsum(rng.normal(0.0, 0.08, (count - tick, n)), axis=0)
    for b in range(10, cases):
        tick = int(rng.integers(1, count - 1))
        locked[b, tick:, b % n] = True
        postures[b, tick:] += np.cumsum(rng.normal(0.0, 0.08, (count - tick, n)), axis=0)
    locked[5, 20:, :] = False  # a temporary lock: frees at tick 20
    postures[6, 12, 1] = np.nan  # NaN after the lock
    postures[7, 2, 0] = np.nan  # NaN before the lock
    postures[10, 9:, :] = np.nan  # NaN to the end
    postures[11, 10:, 2] += np.pi * 2.0  # a continuous joint's record jumps by 2 pi: wrapped
    postures[12, count - 1, 0] = 3.1  # beyond +-170 deg at the last tick
    position_error = np.abs(rng.normal(0.0, 2e-4, (cases, count)))
    position_error[13, 0] = 2 * TOLERANCE  # tracking at the first tick
    position_error[14, count - 1] = 2 * TOLERANCE  # tracking at the last tick
    position_error[15, 6] = np.nan  # NaN offends nothing
    sigma = rng.uniform(0.2, 1.0, (cases, count))
    sigma[8, 4] = np.nan
    sigma[9, 30] = MARGIN / 2
    sigma[13, 0] = MARGIN / 2  # a tie at tick 0: tracking wins
    within = np.abs(postures) <= np.deg2rad(170.0)
    within_limits = within.all(axis=2) | np.isnan(postures).any(axis=2)
    collision = np.zeros((cases, count), dtype=bool)
    collision[4, 0] = True  # collision at the first tick
    collision[3, count - 1] = True  # and at the last
    return Execution(
        times=times,
        postures=postures,
        position_error=position_error,
        sigma_min=sigma,
        within_limits=within_limits,
        collision=collision,
        locked=locked,
        rate_hz=1.0 / float(np.mean(np.diff(times))),
    )


def test_hand_records_match_the_numpy_code() -> None:
    """Each case, with no motion limits and with limits that bind, equal bit for bit."""
    kinds = set()
    for seed in range(4):
        run = hand_record(np.random.default_rng(seed))
        for velocity, acceleration in ((np.inf, np.inf), (150.0, np.inf), (400.0, 8000.0)):
            robot = planar_robot_with(velocity, acceleration)
            kinds |= {e.kind for e in check_record(run, robot, TOLERANCE, MARGIN)}
    assert kinds == {
        "tracking",
        "joint_limit",
        "collision",
        "singularity",
        "velocity",
        "acceleration",
    }


def test_hand_record_numbers_at_the_edges() -> None:
    """The edge cases come out as the formulas say (beyond agreeing with the oracle)."""
    run = hand_record(np.random.default_rng(0))
    count = len(run.times)
    numbers = run_numbers(run, planar_robot_with())
    assert numbers.lock_tick[1] == 0 and numbers.lock_tick[2] == count - 1
    assert numbers.lock_tick[3] == count  # never locks: nothing after it
    assert numbers.velocity_jump[3] == 0.0 and numbers.extra_path[3] == 0.0
    assert numbers.sigma_min[3] == np.inf and numbers.limit_distance[3] == np.inf
    assert numbers.velocity_jump[2] == 0.0 and numbers.extra_path[2] == 0.0  # last tick
    assert numbers.sigma_min[2] == run.sigma_min[2, -1]
    assert np.isnan(numbers.extra_path[6]) and np.isnan(numbers.limit_distance[6])
    assert np.isfinite(numbers.limit_distance[7])  # its NaN is before its lock
    assert numbers.lock_tick[8] == 1 and np.isnan(numbers.sigma_min[8])
    events = first_events(run, TOLERANCE, MARGIN, planar_robot_with())
    assert events[13] is not None and (events[13].time, events[13].kind) == (0.0, "tracking")
    assert events[14] is not None and events[14].time == run.times[-1]
    assert events[4] is not None and (events[4].time, events[4].kind) == (0.0, "collision")
    assert events[12] is not None and events[12].kind == "joint_limit"


def test_the_comparison_can_fail() -> None:
    """Non-vacuity: the oracle tells a changed record, and the fast paths see the change."""
    run = hand_record(np.random.default_rng(1))
    robot = planar_robot_with(150.0, 8000.0)
    before = run_numbers(run, robot)
    moved = replace(run, postures=run.postures.copy())
    moved.postures[4, -1, 0] += 1e-9
    after = run_numbers(moved, robot)
    assert after.extra_path[4] != before.extra_path[4]
    assert oracle_run_numbers(moved, robot)["extra_path"][4] == after.extra_path[4]
    with pytest.raises(AssertionError):
        np.testing.assert_array_equal(
            before.extra_path, oracle_run_numbers(moved, robot)["extra_path"]
        )
    events = first_events(run, TOLERANCE, MARGIN, robot)
    assert events != first_events(run, TOLERANCE / 10, MARGIN, robot)


def test_threaded_blocks_match_the_numpy_code(monkeypatch: pytest.MonkeyPatch) -> None:
    """A record large enough to be split over threads (2 x PARALLEL_ROWS runs and more)."""
    monkeypatch.setenv("FTP_THREADS", "2")
    runs = [hand_record(np.random.default_rng(seed)) for seed in range(33)]
    merged = Execution(
        times=runs[0].times,
        postures=np.concatenate([runs[0].postures[:1]] + [r.postures for r in runs]),
        position_error=np.concatenate(
            [runs[0].position_error[:1]] + [r.position_error for r in runs]
        ),
        sigma_min=np.concatenate([runs[0].sigma_min[:1]] + [r.sigma_min for r in runs]),
        within_limits=np.concatenate([runs[0].within_limits[:1]] + [r.within_limits for r in runs]),
        collision=np.concatenate([runs[0].collision[:1]] + [r.collision for r in runs]),
        locked=np.concatenate([runs[0].locked[:1]] + [r.locked for r in runs]),
        rate_hz=runs[0].rate_hz,
    )
    assert len(merged.postures) >= 512
    assert check_record(merged, planar_robot_with(150.0, 8000.0), TOLERANCE, MARGIN)


FLOATS = st.sampled_from([0.0, 0.1, -0.1, 0.5, 1.5, -2.9, 3.2, np.pi, -np.pi, 7.0, np.nan])


@st.composite
def records(draw: st.DrawFn) -> Execution:
    """Small records (up to 5 runs of 2 to 9 ticks) of values near the limits and NaN."""
    batch = draw(st.integers(1, 5))
    count = draw(st.integers(2, 9))
    n = 3
    shape = (batch, count, n)
    postures = np.array(
        draw(st.lists(FLOATS, min_size=batch * count * n, max_size=batch * count * n))
    )
    locked = np.array(draw(st.lists(st.booleans(), min_size=postures.size, max_size=postures.size)))
    flags = st.lists(st.booleans(), min_size=batch * count, max_size=batch * count)
    errors = st.lists(
        st.sampled_from([0.0, TOLERANCE, 2 * TOLERANCE, np.nan]),
        min_size=batch * count,
        max_size=batch * count,
    )
    sigmas = st.lists(
        st.sampled_from([MARGIN, MARGIN / 2, 1.0, np.nan]),
        min_size=batch * count,
        max_size=batch * count,
    )
    times = np.cumsum(
        np.r_[
            0.0,
            draw(
                st.lists(st.sampled_from([0.01, 0.02, 0.5]), min_size=count - 1, max_size=count - 1)
            ),
        ]
    )
    return Execution(
        times=times,
        postures=postures.reshape(shape),
        position_error=np.array(draw(errors)).reshape(batch, count),
        sigma_min=np.array(draw(sigmas)).reshape(batch, count),
        within_limits=np.array(draw(flags)).reshape(batch, count),
        collision=np.array(draw(flags)).reshape(batch, count),
        locked=locked.reshape(shape),
        rate_hz=50.0,
    )


@settings(max_examples=150, deadline=None)
@given(run=records(), limits=st.sampled_from([(np.inf, np.inf), (20.0, np.inf), (300.0, 2000.0)]))
def test_drawn_records_match_the_numpy_code(run: Execution, limits: tuple[float, float]) -> None:
    check_record(run, planar_robot_with(*limits), TOLERANCE, MARGIN)


@nb.njit(cache=False)
def _sum(values: np.ndarray) -> float:  # pragma: no cover - compiled
    return numpy_sum(values, values.shape[0])


def test_numpy_sum_is_numpys_pairwise_order() -> None:
    """``numpy_sum`` equals ``np.add.reduce`` bit for bit; a plain left-to-right sum does not."""
    rng = np.random.default_rng(3)
    plain_differs = False
    for count in [*range(0, 40), 127, 128, 129, 200, 256, 300, 1025]:
        for _ in range(50):
            values = rng.normal(size=count) ** 2 * 10.0 ** rng.uniform(-4, 4)
            assert _sum(values) == np.add.reduce(values), count
            plain = 0.0
            for v in values:
                plain += v
            plain_differs |= plain != np.add.reduce(values)
    assert plain_differs  # the order matters: the check can fail


# --- executed runs of a small task -----------------------------------------------------------


@pytest.fixture(scope="module")
def executed() -> tuple[ftp.PlanningProblem, Execution, np.ndarray]:
    """The planar example at 20 steps, every (joint, step) failure run by the executor."""
    task = replace(ftp.load_task(SHIPPED), steps=20)
    task = replace(task, settings=replace(task.settings, spacing_deg=4.0))
    plan = ftp.plan(task, certified=False)
    assert plan.trajectory is not None
    problem = plan.problem
    law = DampedLeastSquares.from_settings(task.settings, task.controller)
    executor = Executor(problem.robot, task.path, law, task.controller.rate_hz)
    failures: list[Failure | None] = [None]
    failures += [Failure(j, float(t)) for j in range(problem.robot.n) for t in plan.times]
    run = executor.run(JointReference(plan.times, plan.trajectory), failures)
    return problem, run, plan.times


def test_executed_runs_match_the_numpy_code(
    executed: tuple[ftp.PlanningProblem, Execution, np.ndarray],
) -> None:
    """The executor's runs, with the task's limits and with motion limits that bind."""
    problem, run, step_times = executed
    robot = problem.robot
    tolerance = problem.task.controller.position_tolerance
    margin = problem.task.settings.sigma_min
    check_record(run, robot, tolerance, margin)
    nominal = velocity_ratios(run.times, run.postures[0], np.ones(robot.n)).max(axis=0)
    accelerations = acceleration_ratios(run.times, run.postures[0], np.ones(robot.n)).max(axis=0)
    # limits a little above the nominal run's largest: failure runs offend, at different ticks
    kinds = set()
    for velocity, acceleration in ((1.01 * nominal, np.inf), (np.inf, 1.01 * accelerations)):
        bound = Robot(
            robot.arm,
            robot.space,
            lower=robot.lower,
            upper=robot.upper,
            velocity_limit=velocity,
            acceleration_limit=acceleration,
        )
        events = check_record(run, bound, tolerance, margin)
        kinds |= {e.kind for e in events}
        assert (
            len({e.time for e in events}) > 1
            and first_events(run, tolerance, margin, bound)[0] is None
        )
    assert kinds == {"velocity", "acceleration"}
    tight = check_record(run, robot, tolerance / 20.0, margin)
    assert {e.kind for e in tight} >= {"tracking"}
    after = AfterFailure.of(run, robot, step_times, (robot.n, len(step_times)))
    oracle = oracle_run_numbers(run, robot)
    for key in ("velocity_jump", "extra_path", "sigma_min", "limit_distance", "lock_tick"):
        np.testing.assert_array_equal(getattr(after, key), oracle[key][1:].reshape(robot.n, -1))
    assert after.nominal_sigma_min == oracle["nominal_sigma_min"]
    assert after.nominal_limit_distance == oracle["nominal_limit_distance"]
    assert np.any(after.velocity_jump > 0) and np.any(after.extra_path != 0)
