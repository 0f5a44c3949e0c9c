"""The planner on the paper's Section 5 example, and its building blocks."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import ftp
from ftp.angles import wrap
from ftp.execution.resolution import DampedLeastSquares
from ftp.planner import PlanningProblem
from ftp.planner.sweep import trace_alternate
from ftp.preimage.polyline import _runs


def test_demo_plan_is_fault_tolerant(planar_plan):
    assert planar_plan.found
    assert planar_plan.check() == []
    assert planar_plan.trajectory.shape == (200, 3)
    # the paper reports at most six disjoint regions per step for this example
    assert 1 <= max(planar_plan.regions_per_step) <= 6
    assert max(planar_plan.regions_per_step) > 1


def test_demo_plan_self_check_with_problem(planar_plan, planar_task):
    problem = PlanningProblem.from_task(planar_task)
    assert planar_plan.check(problem) == []


def test_trajectory_is_smooth(planar_plan):
    steps = np.linalg.norm(np.diff(planar_plan.trajectory, axis=0), axis=1)
    # path moves 0.019 m per step; joint motion per step stays small (no jumps)
    assert steps.max() < 0.15


def test_last_step_sets_are_sigma_cap_s(planar_plan):
    last = planar_plan.sets[-1]
    np.testing.assert_array_equal(last.tolerant, last.in_s)


def test_tolerant_sets_nest_into_s(planar_plan):
    for sets in planar_plan.sets:
        assert not np.any(sets.tolerant & ~sets.in_s)


def test_locked_joint_never_moves(planar_task):
    problem = PlanningProblem.from_task(planar_task)
    rng = np.random.default_rng(0)
    from ftp.preimage import find_preimage

    pre = find_preimage(problem.kmap, problem.targets[10], problem.spacing, rng)
    n = 3
    starts = np.tile(pre.postures[::50], (n, 1))
    locked = np.repeat(np.eye(n, dtype=bool), len(pre.postures[::50]), axis=0)
    ends, ok = trace_alternate(problem, starts, locked, 10)
    np.testing.assert_array_equal(ends[locked], starts[locked])
    err, _ = problem.kmap.error_and_jacobian(ends[ok], problem.targets[11], jacobian=False)
    assert np.abs(err).max() < 1e-6


def _near_boundary(verdict: np.ndarray, pre, index: int, reach: int) -> bool:
    """Whether the verdict changes within ``reach`` samples of ``index`` along its loop."""
    idx = [index]
    for step in (pre.next_index, pre.prev_index):
        i = index
        for _ in range(reach):
            i = step[i]
            idx.append(i)
    near = verdict[np.array(idx)]
    return bool(near.any() and not near.all())


def test_verdicts_do_not_change_when_sampling_is_refined(planar_task):
    task = replace(planar_task, steps=60)
    # the sets are the point: planned (ftp.solve), not certified
    coarse = ftp.solve(ftp.PlanningProblem.from_task(task, task.settings.updated(spacing_deg=1.0)))
    fine = ftp.solve(ftp.PlanningProblem.from_task(task, task.settings.updated(spacing_deg=0.25)))
    assert coarse.found and fine.found
    disagreements = total = 0
    for sc, sf in zip(coarse.sets, fine.sets):
        a, b, s, dist = sf.preimage.locate(sc.preimage.postures)
        assert dist.max() < 1e-3
        nearest = np.where(s < 0.5, a, b)
        for j in range(3):
            differ = sf.tolerant[j][nearest] != sc.tolerant[j]
            total += differ.size
            for i in np.flatnonzero(differ):
                # only next to a boundary: two coarse spacings (8 fine samples)
                assert _near_boundary(sf.tolerant[j], sf.preimage, nearest[i], 8) or (
                    _near_boundary(sc.tolerant[j], sc.preimage, i, 2)
                ), "verdict changed away from a boundary"
                disagreements += 1
    assert disagreements / total < 0.005


def test_runs_on_a_circle():
    mask = np.array([1, 1, 0, 0, 1, 1, 1, 0, 1], dtype=bool)
    runs = _runs(mask, closed=True)
    as_sets = sorted(sorted(r.tolist()) for r, _ in runs)
    assert as_sets == [[0, 1, 8], [4, 5, 6]]
    assert _runs(np.ones(5, dtype=bool), closed=True)[0][1] is True
    assert _runs(np.zeros(5, dtype=bool), closed=True) == []


def test_no_solution_near_the_outer_workspace_boundary(tmp_path, planar_task):
    from ftp.path import CirclePath

    path = CirclePath(np.zeros(2), 2.9, np.array([0, 0, 1.0]), np.array([2.9, 0.0]), 10.0)
    task = replace(planar_task, path=path, steps=40)
    plan = ftp.plan(task, planar_task.settings.updated(spacing_deg=1.0))
    assert not plan.found
    assert plan.trajectory is None and plan.blocking is not None
    assert plan.blocking.blocking_joints
    assert "no fault-tolerant trajectory" in plan.blocking.message
    assert plan.summary()["blocking"]["joints"] == plan.blocking.blocking_joints


def test_dls_inverse_is_pseudo_inverse_away_from_singularities():
    rng = np.random.default_rng(1)
    jac = rng.normal(size=(20, 2, 3))
    law = DampedLeastSquares(damping=0.01, threshold=1e-6)
    np.testing.assert_allclose(law.inverse(jac), np.linalg.pinv(jac), atol=1e-9)


def test_dls_velocity_tracks_and_respects_locks():
    rng = np.random.default_rng(2)
    jac = rng.normal(size=(10, 2, 3))
    err = rng.normal(size=(10, 2))
    law = DampedLeastSquares(threshold=1e-6, gain=2.0, nullspace_gain=0.0)
    locked = np.zeros((10, 3), dtype=bool)
    locked[:, 1] = True
    qdot = law.velocity(jac, err, locked=locked)
    assert np.all(qdot[:, 1] == 0.0)
    reduced = jac.copy()
    reduced[:, :, 1] = 0.0
    np.testing.assert_allclose(np.einsum("nij,nj->ni", reduced, qdot), 2.0 * err, atol=1e-8)


def test_dls_nullspace_term_moves_toward_reference_without_task_motion():
    rng = np.random.default_rng(3)
    jac = rng.normal(size=(5, 2, 3))
    q = rng.uniform(-1, 1, (5, 3))
    q_ref = q + rng.normal(scale=0.1, size=(5, 3))
    law = DampedLeastSquares(threshold=1e-6, nullspace_gain=1.0)
    qdot = law.velocity(jac, np.zeros((5, 2)), q=q, q_reference=q_ref)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", jac, qdot), 0.0, atol=1e-9)
    assert np.all(np.einsum("ni,ni->n", qdot, wrap(q_ref - q)) >= 0)


@pytest.mark.parametrize("field", ["steps"])
def test_plan_summary_fields(planar_plan, field):
    summary = planar_plan.summary()
    for key in ("found", "fault_tolerant", "steps", "joints", "regions_per_step", "elapsed_s"):
        assert key in summary
    assert summary[field] == 200


def test_diagnosis_names_the_joint_that_pinches_a_when_regions_do_not_connect():
    import networkx as nx

    from ftp.planner.graph import diagnose

    # regions (k, 0) linked for k = 0..3 only; A never empty; joint2 alone
    # excludes most samples around the break
    graph = nx.DiGraph()
    for k in range(6):
        graph.add_node((k, 0), step=k)
    for k in range(3):
        graph.add_edge((k, 0), (k + 1, 0))
    graph.add_edge((4, 0), (5, 0))
    times = np.linspace(0.0, 5.0, 6)
    acceptable = np.array([9, 5, 2, 1, 4, 9])
    tolerant = np.full((3, 6), 50)
    exclusive = np.zeros((3, 6), dtype=int)
    exclusive[1, 2:5] = [7, 12, 6]
    exclusive[0, 3] = 3
    blocking = diagnose(graph, acceptable, tolerant, ["j1", "j2", "j3"], times, exclusive)
    assert blocking.furthest_step == 3
    assert blocking.blocking_joints == ["j2"]
    assert "reach step 3" in blocking.message
    assert "at most 1 sample(s) wide" in blocking.message
    assert "j2's (25 samples" in blocking.message


def test_alternate_curves_survive_exactly_from_tolerant_postures(planar_plan):
    from ftp.viz.figures import alternate_curves

    sets0 = planar_plan.sets[0]
    agree = total = 0
    for j in range(3):
        curves = alternate_curves(planar_plan, j, count=12)
        candidates = np.flatnonzero(sets0.in_s[j])
        order = candidates[np.argsort(sets0.preimage.alpha[candidates])]
        picks = order[np.linspace(0, len(order) - 1, 14).astype(int)[1:-1]]
        survived = ~np.isnan(curves[:, -1])
        agree += int(np.sum(survived == sets0.tolerant[j, picks]))
        total += len(picks)
    assert total == 36
    assert agree >= 35  # forward tracing and the backward sweep agree (boundary samples aside)
