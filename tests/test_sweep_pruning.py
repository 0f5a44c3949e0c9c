"""The sweep computes only what can change a set, and its sets are those of computing everything.

:func:`~ftp.planner.sweep.feasible` asks for singular values only where the
limits and coal hold, and :func:`~ftp.planner.sweep.sweep_tolerant_sets`
traces an alternate trajectory only for a (sample, joint) in S whose next
tolerant set is not empty. The independent answer here is the sweep as
written before that pruning: every sample's Jacobian, every sample's
alternate trajectory for every joint, the landing value of each, multiplied
by membership in S (paper eq. 5). The two must agree bit for bit, on a
polyline (planar 3R, r = 1), a 7-joint pose (Panda, r = 1, most samples
outside its limits) and a mesh (planar 4R, r = 2).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from conftest import TASKS

import ftp
from ftp.linalg import reduced_above_floor, smallest_singular_values
from ftp.planner import PlanningProblem
from ftp.planner.sweep import (
    StepSets,
    compute_preimages,
    feasible,
    sweep_tolerant_sets,
    trace_alternate,
)


def _feasible_everywhere(problem: PlanningProblem, postures: np.ndarray, target: np.ndarray):
    """S and passable with every sample's Jacobian and every in-limits sample's coal check."""
    ok = problem.in_limits(postures)
    inside = np.flatnonzero(ok)
    ok[inside] = ~problem.robot.world.collisions(postures[inside])
    _, jac = problem.kmap.error_and_jacobian(postures, target)
    floor = problem.sigma_floor
    return ok[None, :] & reduced_above_floor(jac, floor), ok & (
        smallest_singular_values(jac) > floor
    )


def _sweep_everything(problem: PlanningProblem, preimages: list) -> tuple[list[StepSets], int]:
    """The backward sweep tracing every (sample, joint) at every step."""
    n = problem.robot.n
    last = problem.steps - 1
    sets: list[StepSets | None] = [None] * problem.steps
    traced = 0
    eye = np.eye(n, dtype=bool)
    for k in range(last, -1, -1):
        pre = preimages[k]
        in_s, passable = _feasible_everywhere(problem, pre.postures, problem.targets[k])
        if k == last:
            tolerance = in_s.astype(float)
        else:
            nxt = sets[k + 1]
            assert nxt is not None
            count = pre.size
            ends, ok = trace_alternate(
                problem, np.tile(pre.postures, (n, 1)), np.repeat(eye, count, axis=0), k
            )
            value = np.empty(n * count)
            landed = np.empty(n * count, dtype=bool)
            for j in range(n):
                block = slice(j * count, (j + 1) * count)
                value[block], landed[block] = preimages[k + 1].landing_value(
                    nxt.tolerance[j], ends[block], j, problem.spacing
                )
            landed &= ok
            traced += n * count
            tolerance = in_s * np.where(landed, value, 0.0).reshape(n, count)
        sets[k] = StepSets(pre, in_s, tolerance, passable)
    return [s for s in sets if s is not None], traced


@pytest.fixture(scope="module", params=["planar3r_paredis", "panda_pose", "planar4r"])
def small_problem(request: pytest.FixtureRequest) -> tuple[PlanningProblem, list]:
    """A shipped task at a few path steps, with its preimages."""
    task = ftp.load_task(TASKS / f"{request.param}.toml")
    steps = {"planar3r_paredis": 40, "panda_pose": 12, "planar4r": 10}[request.param]
    problem = PlanningProblem.from_task(replace(task, steps=steps))
    return problem, compute_preimages(problem)


def test_feasible_equals_the_jacobian_of_every_sample(
    small_problem: tuple[PlanningProblem, list],
) -> None:
    problem, preimages = small_problem
    outside = 0
    for k in (0, len(preimages) // 2, len(preimages) - 1):
        postures = preimages[k].postures
        got = feasible(problem, postures, problem.targets[k])
        in_s, passable = _feasible_everywhere(problem, postures, problem.targets[k])
        np.testing.assert_array_equal(got.in_s, in_s)
        np.testing.assert_array_equal(got.passable, passable)
        outside += int((~problem.in_limits(postures)).sum())
    if problem.robot.n == 7:  # not vacuous: the Panda's preimages leave its limits
        assert outside > 0


def test_pruned_sweep_equals_the_sweep_of_everything(
    small_problem: tuple[PlanningProblem, list],
) -> None:
    problem, preimages = small_problem
    swept = sweep_tolerant_sets(problem, preimages)
    reference, traced_all = _sweep_everything(problem, preimages)
    assert len(swept.sets) == len(reference)
    for got, want in zip(swept.sets, reference):
        np.testing.assert_array_equal(got.in_s, want.in_s)
        np.testing.assert_array_equal(got.passable, want.passable)
        np.testing.assert_array_equal(got.tolerance, want.tolerance)
    # the pruning traced fewer, and the trajectories it left out are the ones
    # membership in S (or an empty next set) zeroes: counted, not assumed
    assert 0 < swept.alternate_steps < traced_all
    assert any(s.tolerant.any() for s in swept.sets)


def test_membership_in_s_matters_where_the_pruning_skips() -> None:
    """Non-vacuity: outside S some alternate trajectories land on values above 0.

    Only membership in S (eq. 5) zeroes them; a pruning that kept those
    values, or skipped them for another reason, would change the sets, and
    the equality test above would catch it.
    """
    task = ftp.load_task(TASKS / "planar3r_paredis.toml")
    problem = PlanningProblem.from_task(replace(task, steps=40))
    preimages = compute_preimages(problem)
    reference, _ = _sweep_everything(problem, preimages)
    n = problem.robot.n
    eye = np.eye(n, dtype=bool)
    landing_outside_s = 0
    for k, pre in enumerate(preimages[:-1]):
        in_s = reference[k].in_s
        ends, ok = trace_alternate(
            problem, np.tile(pre.postures, (n, 1)), np.repeat(eye, pre.size, axis=0), k
        )
        for j in range(n):
            block = slice(j * pre.size, (j + 1) * pre.size)
            value, landed = preimages[k + 1].landing_value(
                reference[k + 1].tolerance[j], ends[block], j, problem.spacing
            )
            landing_outside_s += int((landed & ok[block] & (value > 0.0) & ~in_s[j]).sum())
    assert landing_outside_s > 100  # 1,459 at this resolution


def test_pruned_sweep_equals_everything_on_the_numpy_path(monkeypatch: pytest.MonkeyPatch) -> None:
    """A task space the kernel does not evaluate (``kernel_kind`` None): numpy traces, same sets."""
    from ftp.planner import sweep

    task = ftp.load_task(TASKS / "planar3r_paredis.toml")
    problem = PlanningProblem.from_task(replace(task, steps=12))
    preimages = compute_preimages(problem)
    monkeypatch.setattr(type(problem.kmap.space), "kernel_kind", None)
    calls = []
    reference_path = sweep.trace_alternate_reference

    def counted(*args):  # type: ignore[no-untyped-def]
        calls.append(1)
        return reference_path(*args)

    monkeypatch.setattr(sweep, "trace_alternate_reference", counted)
    swept = sweep_tolerant_sets(problem, preimages)
    assert calls  # the numpy path ran
    reference, traced_all = _sweep_everything(problem, preimages)
    for got, want in zip(swept.sets, reference):
        np.testing.assert_array_equal(got.tolerance, want.tolerance)
    assert 0 < swept.alternate_steps < traced_all
