"""A verdict must not depend on settings that only buy accuracy.

The landing test of an alternate trajectory corrects until it lands (up to the
``correctors`` cap), so the F_j memberships do not change with the cap once it
is large enough; a "none" verdict is re-checked at a refined resolution
(:func:`ftp.planner.plan.refined_settings`) before it is reported, and the
report says how near the tolerant sets came to intersecting.
"""

from __future__ import annotations

import importlib
from dataclasses import FrozenInstanceError, replace

import numpy as np
import pytest
from conftest import TASKS

import ftp
from ftp.path import CirclePath
from ftp.planner import PlanningProblem, solve
from ftp.planner import sweep as sweep_module
from ftp.planner.graph import closest_intersection
from ftp.planner.plan import refined_settings
from ftp.planner.sweep import LANDING_TOLERANCE, compute_preimages, sweep_tolerant_sets
from ftp.planner.verdict import (
    NONE_EXISTS,
    NONE_FOUND,
    NOT_RECHECKED,
    Blocking,
    Closest,
    Recheck,
    StepCauses,
)

# the module (ftp.planner.plan is also the name of the function)
plan_module = importlib.import_module("ftp.planner.plan")


def _memberships(problem: PlanningProblem, preimages: list, correctors: int) -> np.ndarray:
    settings = problem.settings.updated(correctors=correctors)
    capped = PlanningProblem.from_task(problem.task, settings, robot=problem.robot)
    sets = sweep_tolerant_sets(capped, preimages).sets
    return np.concatenate([s.tolerant.ravel() for s in sets])


def test_landing_verdict_does_not_depend_on_the_corrector_cap(planar_task: ftp.Task) -> None:
    task = replace(planar_task, steps=60)
    problem = PlanningProblem.from_task(task)
    preimages = compute_preimages(problem)
    at_10 = _memberships(problem, preimages, 10)
    at_30 = _memberships(problem, preimages, 30)
    np.testing.assert_array_equal(at_10, at_30)
    # not vacuous: one fixed corrector step (the rule of commit 5206043) loses
    # alternate trajectories that a second step lands (thousands of samples)
    at_1 = _memberships(problem, preimages, 1)
    assert (at_10 & ~at_1).sum() > 1000
    assert not (at_1 & ~at_10).any()  # more correction never un-lands one


def test_alternate_trajectories_that_land_are_on_the_path(planar_problem) -> None:
    """Independent check of the landing claim: forward kinematics at the ends."""
    problem = planar_problem
    preimages = compute_preimages(
        replace(problem, times=problem.times[:12], targets=problem.targets[:12])
    )
    k = 10
    n = problem.robot.n
    starts = np.tile(preimages[k].postures, (n, 1))
    locked = np.repeat(np.eye(n, dtype=bool), preimages[k].size, axis=0)
    ends, ok = sweep_module.trace_alternate(problem, starts, locked, k)
    assert ok.any()
    np.testing.assert_array_equal(ends[locked], starts[locked])
    for q in ends[ok][::97]:
        tip = problem.robot.tip_pose_world(q).translation[:2]
        assert np.linalg.norm(tip - problem.targets[k + 1]) < LANDING_TOLERANCE


def test_refined_settings_halve_the_spacing_and_double_the_rest() -> None:
    settings = ftp.PlannerSettings(spacing_deg=3.0, substeps=3, correctors=10)
    finer = refined_settings(settings)
    assert (finer.spacing_deg, finer.substeps, finer.correctors) == (1.5, 6, 20)
    assert isinstance(finer.substeps, int) and isinstance(finer.correctors, int)
    assert finer.sigma_min == settings.sigma_min and finer.seed == settings.seed


def test_closest_intersection_against_brute_force() -> None:
    rng = np.random.default_rng(3)
    names = ["a", "b", "c", "d"]
    tolerant = [rng.random((4, 50)) < 0.75 for _ in range(6)]
    tolerant[2][:, :] = tolerant[2] & ~np.all(tolerant[2], axis=0)  # A empty at step 2
    tolerant[4][1] = False  # F_b empty at step 4: nobody tolerates b
    blocking = Blocking(empty_steps=[2, 4])
    closest = closest_intersection(tolerant, blocking, names)
    # brute force, one posture and one left-out joint at a time
    best = {}
    for k in (2, 4):
        size = tolerant[k].shape[1]
        counts = [int(tolerant[k][:, i].sum()) for i in range(size)]
        shares = []
        for b in range(4):
            others = [j for j in range(4) if j != b]
            inside = [i for i in range(size) if all(tolerant[k][j, i] for j in others)]
            shares.append(len(inside) / size)
        best[k] = (max(counts), max(shares), names[int(np.argmax(shares))])
    worst = min(best, key=lambda k: best[k][:2])
    assert closest.step == worst
    assert (closest.tolerated, closest.blocking_joint) == (best[worst][0], best[worst][2])
    assert closest.share_without == pytest.approx(best[worst][1])
    assert closest.largest_acceptable == 0 and closest.steps == [2, 4] and closest.joints == 4
    # at step 4 alone nobody tolerates b's failure: b blocks, with |F_b| = 0
    only_4 = closest_intersection(tolerant, Blocking(empty_steps=[4]), names)
    assert (only_4.step, only_4.blocking_joint, only_4.share_blocking) == (4, "b", 0.0)
    assert only_4.tolerated == 3 and only_4.share_without == pytest.approx(best[4][1])
    # A non-empty everywhere: the five steps around the furthest one reached
    around = closest_intersection(tolerant, Blocking(furthest_step=1), names)
    assert around.steps == [0, 1, 2, 3]


def test_a_blocking_renders_its_parts_in_order_and_cannot_be_patched() -> None:
    """The message is the reason, closest miss, causes, re-check and best-effort line, as set."""
    closest = Closest(
        steps=[3, 4],
        largest_acceptable=0,
        step=4,
        tolerated=2,
        joints=3,
        blocking_joint="b",
        share_without=0.25,
        share_blocking=0.5,
    )
    cause = StepCauses(
        joint="b",
        step=4,
        samples=10,
        tolerant=0,
        limits=5,
        limits_by_joint={"a": 5},
        obstacles={"post": 1},
        self_collision=0,
        singular=0,
    )
    reason = "no fault-tolerant trajectory exists for this task."
    base = Blocking(empty_steps=[3, 4], reason=reason, times=(0.0, 0.5, 1.0, 1.5, 2.0))
    assert base.message == reason
    with pytest.raises(FrozenInstanceError):
        base.closest = closest  # type: ignore[misc]
    tried = {"spacing_deg": 1.0, "substeps": 6, "correctors": 20}
    refined_times = (0.0, 0.25, 0.5, 0.75, 1.0)
    full = replace(
        base,
        closest=closest,
        causes=(cause,),
        sigma_min=0.01,
        recheck=Recheck(tried, closest=closest, times=refined_times),
        no_best_effort=True,
    )
    miss = (
        "the best posture tolerates 2 of 3 failures; 25.0% of the preimage tolerates every "
        "failure but b's and 50.0% tolerates b's, and the two do not meet (largest |A| over "
        "steps 3-4: 0 sample(s))."
    )
    assert full.message.split("\n") == [
        reason,
        "  Closest: at step 4 (t = 2.00 s) " + miss,
        "  Why b's failure is not tolerated at steps 4 (10 preimage samples): joint limits "
        "50.0% (most: a), self-collision 0.0%, obstacle 'post' 10.0%, singularity floor 0.0%, "
        "alternate left the limits 0.0%, alternate below the floor 0.0%, alternate did not "
        "land 0.0%, landed outside F_j at the next step 0.0%.",
        "    Could help: widen the limits of a.",
        "Re-checked at a refined resolution (spacing_deg = 1, substeps = 6, correctors = 20): "
        "also none.",
        "  Refined: Closest: at step 4 (t = 1.00 s) " + miss,
        "No best-effort trajectory either: no sequence of postures within the limits, "
        "collision free and away from singularities links the path's steps.",
    ]
    assert base.message == reason  # replace made a new record
    first = {"spacing_deg": 2.0, "substeps": 3, "correctors": 10}
    own = replace(base, recheck=Recheck(tried, first=first))
    assert own.message == (
        f"{reason}\nRe-checked at a refined resolution (spacing_deg = 1, substeps = 6, "
        "correctors = 20): also none; the reasons above are the refined attempt's (the first, "
        "at spacing_deg = 2, substeps = 3, correctors = 10, found none either)."
    )


def test_refinement_rescues_a_coarse_none(monkeypatch, planar_task: ftp.Task) -> None:
    """The coarse attempt is made to miss (F_1 emptied at one step); the refined one finds."""
    task = replace(planar_task, steps=40)
    settings = planar_task.settings.updated(spacing_deg=4.0)
    original = plan_module.sweep_tolerant_sets
    seen = {}

    def sabotaged(problem, preimages, progress=None, on_step=None):
        result = original(problem, preimages, progress, on_step)
        if problem.settings.spacing_deg == 4.0:
            sets = result.sets[20]
            seen["kept"] = sets.tolerant[1:].all(axis=0).mean()
            sets.tolerance[0] = 0.0
        return result

    monkeypatch.setattr(plan_module, "sweep_tolerant_sets", sabotaged)
    problem = PlanningProblem.from_task(task, settings)
    plan = solve(problem)
    assert plan.found and plan.blocking is None
    assert plan.settings == refined_settings(settings)
    assert plan.check(plan.problem) == []
    coarse, refined = plan.refinements
    assert (coarse["spacing_deg"], coarse["found"]) == (4.0, False)
    assert (refined["spacing_deg"], refined["substeps"], refined["found"]) == (
        2.0,
        6,
        True,
    )
    closest = coarse["closest"]
    assert (closest["step"], closest["blocking_joint"], closest["share_blocking"]) == (
        20,
        "joint1",
        0.0,
    )
    assert closest["tolerated"] == 2 and closest["share_without"] == pytest.approx(
        seen["kept"], abs=1e-4
    )
    assert plan.summary()["refinements"] == plan.refinements
    assert "unrefined attempt" in plan.timings


def test_impossible_task_stays_none_after_refinement(planar_task: ftp.Task) -> None:
    """Near the outer workspace boundary no posture tolerates every failure."""
    path = CirclePath(np.zeros(2), 2.9, np.array([0, 0, 1.0]), np.array([2.9, 0.0]), 10.0)
    task = replace(planar_task, path=path, steps=40)
    plan = ftp.plan(task, planar_task.settings.updated(spacing_deg=2.0))
    assert not plan.found and plan.blocking is not None
    assert [r["found"] for r in plan.refinements] == [False, False]
    assert [r["spacing_deg"] for r in plan.refinements] == [2.0, 1.0]
    message = plan.blocking.message
    assert "no fault-tolerant trajectory" in message
    assert "Re-checked at a refined resolution" in message and "also none" in message
    assert message.count("Closest:") == 2
    closest = plan.blocking.closest
    assert closest is not None
    # independent: recount the returned plan's sets
    sets = plan.sets
    assert closest.largest_acceptable == max(int(sets[k].acceptable.sum()) for k in closest.steps)
    assert closest.tolerated == int(sets[closest.step].tolerant.sum(axis=0).max())
    assert closest.tolerated < len(plan.joint_names)
    summary = plan.summary()
    assert summary["blocking"]["closest"]["step"] == closest.step
    assert len(summary["refinements"]) == 2


def test_a_none_not_rechecked_claims_none_found_not_none_exists(planar_task: ftp.Task) -> None:
    """Without the re-check (``refine=False``, ``ftp plan --no-refine``) "none" is "found"."""
    path = CirclePath(np.zeros(2), 2.9, np.array([0, 0, 1.0]), np.array([2.9, 0.0]), 10.0)
    task = replace(planar_task, path=path, steps=20)
    problem = PlanningProblem.from_task(task, planar_task.settings.updated(spacing_deg=2.0))
    plan = solve(problem, refine=False)
    assert not plan.found and plan.blocking is not None and plan.refinements == []
    assert plan.blocking.not_rechecked and plan.blocking.recheck is None
    message = plan.blocking.message
    assert message.startswith(NONE_FOUND) and NONE_EXISTS not in message
    assert message.endswith(NOT_RECHECKED)
    assert plan.summary()["blocking"]["not_rechecked"] is True
    # non-vacuity: the re-checked verdict on the same problem does claim "none exists"
    rechecked = solve(problem)
    assert rechecked.blocking is not None and not rechecked.blocking.not_rechecked
    assert rechecked.blocking.message.startswith(NONE_EXISTS)
    assert NOT_RECHECKED not in rechecked.blocking.message
    assert rechecked.summary()["blocking"]["not_rechecked"] is False
    # a structural verdict is a proof: it never needs the re-check
    assert not Blocking.structural([]).not_rechecked


@pytest.mark.parametrize(
    ("lower_deg", "upper_deg", "beyond"),
    [
        ([-100, -150, -150], [100, 150, 150], ()),  # inside [-180, 180]: searched whole
        ([-270, -150, -150], [270, 150, 150], ()),  # covers the turn: searched whole
        ([-100, -150, -150], [200, 150, 150], ("joint1",)),  # past +180, not the turn
        ([-100, 100, -150], [100, 300, 150], ("joint2",)),  # the Kinova's kind: 47-313 deg
    ],
)
def test_joints_searched_in_part_are_named(
    planar_task: ftp.Task, lower_deg: list[float], upper_deg: list[float], beyond: tuple[str, ...]
) -> None:
    task = replace(planar_task, lower=np.deg2rad(lower_deg), upper=np.deg2rad(upper_deg))
    problem = PlanningProblem.from_task(task)
    assert problem.joints_beyond_the_window == beyond
    # independent: a wrapped angle grid in [-180, 180) misses part of the range exactly then
    for j, name in enumerate(problem.robot.joint_names):
        turns = np.arange(-720.0, 720.0, 0.5)  # [deg], every angle the joint may take
        allowed = turns[(turns >= lower_deg[j]) & (turns <= upper_deg[j])]
        wrapped = (allowed + 180.0) % 360.0 - 180.0
        searched = wrapped[(wrapped >= lower_deg[j]) & (wrapped <= upper_deg[j])]
        missed = len(np.unique(wrapped)) > len(np.unique(searched))
        assert missed == (name in beyond), name


def test_a_none_with_joints_searched_in_part_is_none_found(planar_task: ftp.Task) -> None:
    """The exact method's "none" is no proof when a joint's range is searched in part."""
    path = CirclePath(np.zeros(2), 2.9, np.array([0, 0, 1.0]), np.array([2.9, 0.0]), 10.0)
    lower, upper = np.deg2rad([-100, -150, -150]), np.deg2rad([200, 150, 150])
    task = replace(planar_task, path=path, steps=20, lower=lower, upper=upper)
    problem = PlanningProblem.from_task(task, planar_task.settings.updated(spacing_deg=2.0))
    plan = solve(problem, refine=False)
    assert not plan.found and plan.blocking is not None
    message = plan.blocking.message
    assert NONE_EXISTS not in message and "not a proof that none exists" in message
    assert "the limits of joint1 reach past +-180 deg" in message
    assert plan.summary()["complete"] is False
    # non-vacuity: the same task with joint1 inside [-180, 180] is complete, and re-checked
    # it claims none exists
    inside = replace(task, upper=np.deg2rad([100, 150, 150]))
    whole = solve(PlanningProblem.from_task(inside, planar_task.settings.updated(spacing_deg=2.0)))
    assert whole.blocking is not None and whole.blocking.message.startswith(NONE_EXISTS)
    assert whole.summary()["complete"] is True


@pytest.mark.slow
def test_refinement_rescues_xarm7_with_one_corrector() -> None:
    """The 5206043 rule (one corrector step) says none; the refined re-check does not."""
    task = ftp.load_task(TASKS / "xarm7_pose.toml")
    plan = ftp.plan(task, task.settings.updated(correctors=1), certified=False)
    assert [r["found"] for r in plan.refinements] == [False, True]
    assert plan.found and plan.settings.correctors == 2
    assert plan.check(plan.problem) == []


def test_sweep_module_constants() -> None:
    assert sweep_module.MIN_CORRECTORS == {1: 1, 2: 3}
    assert ftp.PlannerSettings().correctors == 10
    with pytest.raises(ftp.InvalidSetting, match="correctors must be at least 1"):
        ftp.PlannerSettings(correctors=0)
