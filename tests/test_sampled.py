"""The sampled method (any r): verdicts against the exact method, F_j by simulation, seeds."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from conftest import TASKS, hand_ratios, run_captured

import ftp
from ftp.exceptions import InvalidSetting
from ftp.pipeline import PlanOptions, build_problem, run
from ftp.planner.sampled import sample_preimages, sweep_sampled
from ftp.planner.sweep import feasible, trace_alternate_reference
from ftp.results import save_plan


def problem_of(name: str, steps: int, **settings: object) -> ftp.PlanningProblem:
    task = ftp.load_task(TASKS / f"{name}.toml")
    task = replace(task, settings=task.settings.updated(**settings))
    return build_problem(task, PlanOptions(steps=steps))


def simulated_membership(problem: ftp.PlanningProblem, postures: np.ndarray, k: int) -> np.ndarray:
    """F_j membership (n, N) of postures at step k, one run at a time, in numpy.

    Independent of :func:`sweep_sampled`'s batching and bookkeeping: each run is the
    numpy reference of the alternate trajectory, step after step, with S checked at
    the start and at every landing.
    """
    n = problem.robot.n
    limit = problem.robot.velocity_limit
    out = np.zeros((n, len(postures)), dtype=bool)
    for s, posture in enumerate(postures):
        for j in range(n):
            q = posture[None, :]
            alive = bool(feasible(problem, q, problem.targets[k]).in_s[j, 0])
            locked = np.zeros((1, n), dtype=bool)
            locked[0, j] = True
            for step in range(k, problem.steps - 1):
                if not alive:
                    break
                ends = trace_alternate_reference(problem, q, locked, step)
                interval = problem.times[step : step + 2]
                chord = hand_ratios(interval, np.vstack([q, ends.postures]), limit)[0]
                fast = bool(np.delete(chord, j).max() > 1.0)  # the locked joint holds still
                alive = bool(ends.in_limits[0] and ends.above_floor[0] and ends.landed[0])
                alive = alive and not fast
                q = ends.postures
                alive = alive and bool(feasible(problem, q, problem.targets[step + 1]).in_s[j, 0])
            out[j, s] = alive
    return out


def test_sampled_membership_is_the_simulated_post_failure_law() -> None:
    problem = problem_of("ur5_xyz", steps=5, samples=10)
    preimages = sample_preimages(problem)
    sets = sweep_sampled(problem, preimages).sets
    tolerant = np.concatenate([s.tolerant for s in sets[:-1]], axis=1)
    for k in range(problem.steps - 1):
        expected = simulated_membership(problem, preimages[k].postures, k)
        np.testing.assert_array_equal(sets[k].tolerant, expected, err_msg=f"step {k}")
    # every sample is on its path point, and the check can fail: both verdicts occur
    for k, pre in enumerate(preimages):
        err, _ = problem.kmap.error_and_jacobian(pre.postures, problem.targets[k], jacobian=False)
        assert np.linalg.norm(err, axis=1).max() < 1e-6
    assert tolerant.any() and not tolerant.all()


def test_sampled_membership_keeps_the_velocity_limits_as_the_simulated_law_does() -> None:
    """With a limit that binds, F_j shrinks, and still matches the simulation (its own chords)."""
    problem = problem_of("ur5_xyz", steps=5, samples=10)
    limited = replace(problem, robot=problem.robot.without_velocity_limits())
    limited.robot.velocity_limit = np.full(problem.robot.n, LIMIT_RAD_S)
    preimages = sample_preimages(limited)
    sets = sweep_sampled(limited, preimages).sets
    free = sweep_sampled(replace(limited, robot=limited.robot.without_velocity_limits()), preimages)
    for k in range(limited.steps - 1):
        expected = simulated_membership(limited, preimages[k].postures, k)
        np.testing.assert_array_equal(sets[k].tolerant, expected, err_msg=f"step {k}")
    with_limit = np.concatenate([s.tolerant for s in sets[:-1]], axis=1)
    without = np.concatenate([s.tolerant for s in free.sets[:-1]], axis=1)
    assert not (with_limit & ~without).any()
    assert with_limit.any() and (without & ~with_limit).any()  # the limit binds, not on all


#: [rad/s]: a limit the UR5's sampled alternate runs of ``ur5_xyz`` (5 steps) break on some.
LIMIT_RAD_S = 0.3


def test_sampled_membership_matches_failure_injection_on_the_certified_trajectory() -> None:
    problem = problem_of("ur5_xyz", steps=6, samples=40)
    plan = ftp.solve(problem, refine=False)
    assert plan.found and plan.trajectory is not None
    # the trajectory's postures are samples the sweep called acceptable; failure
    # injection at those postures (the steps) tolerates every failure
    check = ftp.execution.verification.verify_trajectory(problem, plan.times, plan.trajectory)
    assert check.tolerated.all()
    # non-vacuity: at a posture the sweep calls intolerant to joint j, injection agrees
    k = 0
    sets = plan.sets[k]
    bad = np.argwhere(~sets.tolerant & sets.in_s)
    assert len(bad), "no intolerant sample in S at step 0"
    j, s = (int(v) for v in bad[0])
    start = sets.preimage.postures[s]
    ends = simulated_membership(problem, start[None, :], k)
    assert not ends[j, 0]


def test_sampled_agrees_with_the_exact_method_on_an_r1_task(tmp_path: Path) -> None:
    # a short version of the shipped planar 3R task (12 steps, where one certification
    # round passes): both methods find a trajectory and the sampled one passes failure
    # injection. The full comparison on the shipped tasks, certification of both and
    # `ftp verify` on the saved results, is the golden suite's (test_golden.py:
    # test_both_methods_agree_on_the_shipped_task)
    exact = ftp.solve(problem_of("planar3r_paredis", steps=12, method="exact"), refine=False)
    sampled = run(problem_of("planar3r_paredis", steps=12, method="sampled", samples=30)).plan
    assert exact.method == "exact" and sampled.method == "sampled"
    assert exact.found and sampled.found
    assert sampled.certified and sampled.check(sampled.problem) == []
    save_plan(sampled, tmp_path / "sampled", figures=False)
    summary = json.loads((tmp_path / "sampled" / "summary.json").read_text())
    assert summary["method"] == "sampled" and summary["complete"] is False
    assert exact.summary()["complete"] is True


def test_the_same_seed_gives_identical_samples_and_sets() -> None:
    problem = problem_of("ur5_xyz", steps=4, samples=12)
    first = sweep_sampled(problem, sample_preimages(problem)).sets
    again = sweep_sampled(problem, sample_preimages(problem)).sets
    for a, b in zip(first, again, strict=True):
        assert np.array_equal(a.preimage.postures, b.preimage.postures)
        assert np.array_equal(a.tolerance, b.tolerance)
    other = problem.refined(problem.settings.updated(seed=1))
    moved = sample_preimages(other)
    assert not np.array_equal(moved[0].postures, first[0].preimage.postures)


def test_a_sampled_none_is_none_found_not_none_exists(tmp_path: Path) -> None:
    # sideways with the shoulder pan locked: only the wrist's 8 cm offset can carry the
    # flange across, so no posture tolerates that failure over a 0.3 m line
    text = (TASKS / "ur5_xyz.toml").read_text()
    text = text.replace(
        "[[0.45, 0.0, 0.15], [0.45, 0.0, 0.35]]", "[[0.45, -0.15, 0.2], [0.45, 0.15, 0.2]]"
    )
    path = tmp_path / "sideways.toml"
    path.write_text(text)
    task = ftp.load_task(path)
    task = replace(task, settings=task.settings.updated(samples=16))
    plan = ftp.solve(build_problem(task, PlanOptions(steps=4)), refine=False)
    assert not plan.found and plan.blocking is not None
    message = plan.blocking.message
    assert "no fault-tolerant trajectory found with 16 postures per step" in message
    assert "no fault-tolerant trajectory exists" not in message
    assert plan.summary()["complete"] is False


def test_method_setting_is_validated() -> None:
    with pytest.raises(InvalidSetting) as info:
        ftp.PlannerSettings(method="guess")
    assert "auto, exact, sampled" in str(info.value)
    assert ftp.PlannerSettings().method_for(1) == "exact"
    assert ftp.PlannerSettings().method_for(2) == "sampled"
    assert ftp.PlannerSettings(method="exact").method_for(2) == "exact"
    assert ftp.PlannerSettings().method_for(3) == "sampled"
    assert ftp.PlannerSettings(method="sampled").method_for(1) == "sampled"


#: Links of robots/planar4r.urdf [m]: with joint1 locked at theta_1 the other three
#: reach only points within 3 links of the elbow (0.75 cos theta_1, 0.75 sin theta_1).
LINK = 0.75


def arc_problem(span_deg: float, samples: int = 60) -> ftp.PlanningProblem:
    """The planar 4R on an arc of radius 2.8 m about its base, ``span_deg`` wide, 8 steps."""
    from ftp.path import PolylinePath

    task = ftp.load_task(TASKS / "planar4r.toml")
    azimuth = np.deg2rad(np.linspace(-span_deg / 2, span_deg / 2, 25))
    points = 2.8 * np.stack([np.cos(azimuth), np.sin(azimuth)], axis=1)
    task = replace(task, path=PolylinePath(points, 4.0, False), steps=8, obstacles=())
    return ftp.PlanningProblem.from_task(task, task.settings.updated(samples=samples))


def reachable_with_joint1_locked(problem: ftp.PlanningProblem, theta1: np.ndarray) -> np.ndarray:
    """Whether every path point is within 3 links of the elbow, per locked angle (N,).

    A necessary condition for a posture to tolerate a joint1 failure: the reduced arm
    (joints 2-4) must still reach the rest of the path from where joint1 stopped.
    """
    elbow = LINK * np.stack([np.cos(theta1), np.sin(theta1)], axis=1)  # (N, 2)
    reach = np.linalg.norm(problem.targets[None, :, :] - elbow[:, None, :], axis=2)
    return np.asarray((reach <= 3 * LINK).all(axis=1))


def test_a_joint1_failure_on_an_arc_about_the_base_needs_the_elbow_in_a_window() -> None:
    # radius 2.8 m: the reduced arm reaches the arc within 37.3 deg of theta_1
    # (2.8^2 + 0.75^2 - 2 * 2.8 * 0.75 cos d <= 2.25^2), so on a 50 deg arc only
    # theta_1 in [-12.3, 12.3] deg can tolerate a joint1 failure at the start
    problem = arc_problem(50.0)
    assert problem.robot.r == 2 and problem.settings.method_for(2) == "sampled"
    preimages = sample_preimages(problem)
    sets = sweep_sampled(problem, preimages).sets
    theta1 = preimages[0].postures[:, 0]
    window = reachable_with_joint1_locked(problem, theta1)
    np.testing.assert_allclose(np.rad2deg(np.abs(theta1[window])).max(), 12.3, atol=3.0)
    tolerant = sets[0].tolerant[0]
    assert not (tolerant & ~window).any()  # every F_1 sample has its elbow in the window
    # non-vacuity: F_1 is not empty, and samples in S outside the window were rejected
    assert tolerant.any()
    assert (sets[0].in_s[0] & ~window).sum() > 10


def test_a_joint1_failure_on_a_wide_arc_about_the_base_is_intolerable_at_the_start() -> None:
    # on an 80 deg arc no theta_1 is within 37.3 deg of both ends: F_1 is empty at
    # step 0 (hand-built), so there is no fault-tolerant trajectory; the sampled
    # method says none found, not none exists
    problem = arc_problem(80.0)
    assert not reachable_with_joint1_locked(
        problem, np.deg2rad(np.arange(-100.0, 100.0, 0.1))
    ).any()
    plan = ftp.solve(problem, refine=False)
    assert not plan.sets[0].tolerant[0].any() and plan.sets[0].in_s[0].any()
    assert not plan.found and plan.blocking is not None
    assert "no fault-tolerant trajectory found with 60 postures per step" in plan.blocking.message
    assert plan.summary()["complete"] is False


def test_info_names_the_method_and_its_work() -> None:
    code, out, _ = run_captured(["info", TASKS / "panda_xyz.toml"])
    assert code == 0
    # n N P(P-1)/2 with n = 7, N = 120, P = 12: 55 440 alternate-trajectory steps at most
    assert "r = 4: plannable by the sampled method" in out
    assert "N = 120 postures per step" in out and "= 5.54e+04 alternate-trajectory steps" in out
    code, out, _ = run_captured(["info", TASKS / "planar3r_paredis.toml"])
    assert code == 0 and "r = 1: plannable by the exact method" in out
    assert "preimage samples per step at spacing_deg = 0.5" in out
