"""Best effort: the most tolerant trajectory when no fault-tolerant one exists.

The task: the planar 3R arm on a straight line out to the edge of its
workspace (reach 3 m). Near the edge the 2R arm left by a failure of joint3
cannot follow the line, so no trajectory tolerates every failure; a
trajectory can still tolerate every failure of joint1 and joint2.
"""

from __future__ import annotations

import itertools
import json
from dataclasses import replace
from pathlib import Path

import networkx as nx
import numpy as np
import pytest
from conftest import ROBOTS, rewrite_result_file, run_captured
from hypothesis import given, settings
from hypothesis import strategies as st

import ftp
from ftp.angles import wrap
from ftp.baselines import pseudo_inverse
from ftp.certification import certification_instants
from ftp.execution.verification import verify_trajectory
from ftp.planner.best_effort import BestEffort, best_sequence, most_tolerant, step_weights
from ftp.study.compare import (
    BEST_EFFORT,
    PLANNER,
    MethodResult,
    compare,
    comparison_markdown,
    typical_start,
)

EDGE_TASK = f"""name = "planar3r-to-the-edge"
[robot]
urdf = "{(ROBOTS / "planar3r.urdf").as_posix()}"
tip = "tip"
[task]
space = "xy"
duration = 5.0
steps = 30
[path]
kind = "polyline"
points = [[1.5, 0.6], [2.8, 0.6]]
[limits]
lower = [-100, -150, -150]
upper = [100, 150, 150]
[planner]
spacing_deg = 2.0
"""


@pytest.fixture(scope="session")
def edge_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("edge") / "edge.toml"
    path.write_text(EDGE_TASK)
    return path


@pytest.fixture(scope="session")
def edge_plan(edge_file: Path) -> ftp.Plan:
    """The best-effort plan of the edge task (about 5 s, with the refinement)."""
    return ftp.plan(ftp.load_task(edge_file), certified=False, best_effort=True)


@pytest.fixture(scope="session")
def edge_check(edge_plan: ftp.Plan) -> ftp.Verification:
    """Its failure injection at the certification's instants."""
    return ftp.verify(edge_plan, certification_instants(edge_plan.times))


@pytest.fixture(scope="session")
def edge_comparison(edge_plan: ftp.Plan) -> list[MethodResult]:
    """``ftp compare``'s rows of the edge task's plan (its default instants)."""
    return compare(edge_plan.problem, planned=edge_plan)


def predicted_score(plan: ftp.Plan, trajectory: np.ndarray, rates: np.ndarray) -> float:
    """The rate-weighted share an arbitrary trajectory is predicted to tolerate.

    Independent of the best-effort search: each posture is located on its
    step's preimage (``in_set``) in each joint's tolerant set, and the steps
    are weighted by the trapezoid rule written out here.
    """
    times = plan.times
    weights = np.zeros(len(times))
    weights[0] = (times[1] - times[0]) / 2
    weights[-1] = (times[-1] - times[-2]) / 2
    weights[1:-1] = (times[2:] - times[:-2]) / 2
    weights /= times[-1] - times[0]
    spacing = float(np.deg2rad(plan.settings.spacing_deg))
    total = 0.0
    for k, sets in enumerate(plan.sets):
        posture = wrap(trajectory[k : k + 1])
        for j, rate in enumerate(rates):
            if sets.preimage.in_set(posture, sets.tolerant[j], spacing)[0]:
                total += weights[k] * rate
    return total


# -- the parts, against answers by hand -------------------------------------


def test_step_weights_are_the_trapezoid_rule() -> None:
    np.testing.assert_allclose(step_weights(np.linspace(0, 4, 5)), [1, 2, 2, 2, 1] / np.array(8))
    np.testing.assert_allclose(step_weights(np.array([0.0, 1.0, 3.0])), [0.5 / 3, 1.5 / 3, 1 / 3])


def test_windows_and_shares_by_hand() -> None:
    tolerated = np.array([[1, 1, 0, 0, 1], [0, 1, 1, 1, 0]], dtype=bool)
    best = BestEffort(["a", "b"], np.linspace(0, 4, 5), tolerated, np.array([0.75, 0.25]))
    # weights 1/8, 2/8, 2/8, 2/8, 1/8
    np.testing.assert_allclose(best.per_joint, [4 / 8, 6 / 8])
    assert best.predicted_tolerated == pytest.approx(0.75 * 4 / 8 + 0.25 * 6 / 8)
    windows = [(w.joint, w.first_step, w.last_step, w.end_s) for w in best.windows()]
    assert windows == [("a", 2, 3, 3.0), ("b", 0, 0, 0.0), ("b", 4, 4, 4.0)]
    summary = best.summary()
    assert summary["predicted_tolerated"]["per_joint"] == {"a": 0.5, "b": 0.75}
    assert summary["intolerant_windows"][0] == {"joint": "a", "steps": [2, 3], "time_s": [2, 3]}


def _layered(draw: st.DrawFn) -> tuple[nx.DiGraph, dict[tuple[int, int], float], int]:
    steps = draw(st.integers(2, 4))
    widths = [draw(st.integers(1, 3)) for _ in range(steps)]
    graph = nx.DiGraph()
    scores = {}
    for k, width in enumerate(widths):
        for i in range(width):
            graph.add_node((k, i), step=k, size=draw(st.integers(1, 5)))
            scores[(k, i)] = draw(st.integers(0, 4)) / 4
    for k in range(steps - 1):
        for i in range(widths[k]):
            for j in range(widths[k + 1]):
                if draw(st.booleans()):
                    graph.add_edge((k, i), (k + 1, j))
    return graph, scores, steps


def _brute_force(graph: nx.DiGraph, scores: dict, steps: int) -> float | None:
    layers = [[v for v, d in graph.nodes(data=True) if d["step"] == k] for k in range(steps)]
    totals = [
        sum(scores[v] for v in path)
        for path in itertools.product(*layers)
        if all(graph.has_edge(a, b) for a, b in zip(path, path[1:]))
    ]
    return max(totals) if totals else None


@settings(max_examples=150, deadline=None)
@given(st.data())
def test_best_sequence_is_the_best_path(data: st.DataObject) -> None:
    """Dynamic programming against enumerating every path of a small layered graph."""
    graph, scores, steps = data.draw(st.composite(_layered)())
    found = best_sequence(graph, scores, steps)
    best = _brute_force(graph, scores, steps)
    if best is None:
        assert found is None
        return
    assert found is not None and len(found) == steps
    assert all(graph.has_edge(a, b) for a, b in zip(found, found[1:]))
    assert sum(scores[v] for v in found) == pytest.approx(best)


def test_the_brute_force_can_tell_a_worse_path() -> None:
    """Non-vacuity: on a graph with two paths the checker above rejects the worse one."""
    graph = nx.DiGraph()
    for node, size in (((0, 0), 1), ((1, 0), 1), ((1, 1), 1)):
        graph.add_node(node, step=node[0], size=size)
    graph.add_edges_from([((0, 0), (1, 0)), ((0, 0), (1, 1))])
    scores = {(0, 0): 0.0, (1, 0): 0.25, (1, 1): 0.5}
    assert best_sequence(graph, scores, 2) == [(0, 0), (1, 1)]
    assert sum(scores[v] for v in [(0, 0), (1, 0)]) != _brute_force(graph, scores, 2)
    graph.remove_edge((0, 0), (1, 1))  # and among equals, ties go to the larger region
    graph.add_node((1, 2), step=1, size=9)
    graph.add_edge((0, 0), (1, 2))
    scores[(1, 2)] = 0.25
    assert best_sequence(graph, scores, 2) == [(0, 0), (1, 2)]


# -- the edge task ----------------------------------------------------------


def test_edge_task_has_no_fault_tolerant_trajectory_but_a_best_effort(
    edge_plan: ftp.Plan,
) -> None:
    assert not edge_plan.found and edge_plan.blocking is not None
    assert "also none" in edge_plan.blocking.message  # the refinement agrees
    assert [r["found"] for r in edge_plan.refinements] == [False, False]
    best = edge_plan.best_effort
    assert best is not None and edge_plan.trajectory is not None
    assert edge_plan.trajectory.shape == (30, 3)
    assert edge_plan.check(edge_plan.problem) == []  # in every F_j it claims, on the path
    # joint1 and joint2 everywhere, joint3 only near the end: about 2/3 and a bit
    assert best.per_joint[:2].tolist() == [1.0, 1.0]
    assert 0.0 < best.per_joint[2] < 0.3
    assert best.predicted_tolerated == pytest.approx(best.per_joint.mean())
    summary = edge_plan.summary()
    assert summary["best_effort"] is True and summary["fault_tolerant"] is summary["found"] is False
    assert summary["predicted_tolerated"]["overall"] == pytest.approx(best.predicted_tolerated)
    assert [w["joint"] for w in summary["intolerant_windows"]] == ["joint3"]


def test_the_prediction_is_what_injection_measures(
    edge_plan: ftp.Plan, edge_check: ftp.Verification
) -> None:
    best = edge_plan.best_effort
    assert best is not None
    measured = edge_check.per_joint_share()  # trapezoid-weighted, as predicted
    assert abs(edge_check.tolerated_share(best.rates) - best.predicted_tolerated) < 0.05
    np.testing.assert_allclose(measured, best.per_joint, atol=0.1)
    # failure by failure at the planner's steps (every third instant)
    at_steps = edge_check.tolerated[:, ::3]
    assert at_steps.shape == best.tolerated.shape
    assert (at_steps == best.tolerated).mean() >= 0.95
    assert edge_check.nominal_event is None  # the unfailed run follows the path


def test_no_other_trajectory_is_predicted_to_do_better(edge_plan: ftp.Plan) -> None:
    """The search's optimum against the same score of the baseline trajectories."""
    best = edge_plan.best_effort
    assert best is not None and edge_plan.trajectory is not None
    own = predicted_score(edge_plan, edge_plan.trajectory, best.rates)
    assert own == pytest.approx(best.predicted_tolerated)  # the independent score agrees
    problem = edge_plan.problem
    start = typical_start(edge_plan)
    least_norm = pseudo_inverse(problem, start)
    assert predicted_score(edge_plan, least_norm, best.rates) <= own + 1e-9
    # non-vacuity: a trajectory of intolerant postures scores below it
    worst = []
    for sets in edge_plan.sets:
        count = sets.tolerant.sum(axis=0).astype(float)
        count[~sets.passable] = np.inf
        worst.append(sets.preimage.postures[int(np.argmin(count))])
    assert predicted_score(edge_plan, np.array(worst), best.rates) < own - 0.1


def test_best_effort_beats_every_baseline(
    edge_plan: ftp.Plan, edge_comparison: list[MethodResult]
) -> None:
    """``ftp compare``'s rows: the best effort's measured share against each baseline's."""
    results = edge_comparison
    methods = [r.method for r in results]
    assert methods[:2] == [PLANNER, BEST_EFFORT] and len(methods) == 5
    assert results[0].verification is None  # no fault-tolerant trajectory
    best = results[1].tolerated_fraction
    assert edge_plan.best_effort is not None
    assert abs(best - edge_plan.best_effort.predicted_tolerated) < 0.05
    for baseline in results[2:]:
        assert best >= baseline.tolerated_fraction, baseline.method
    table = comparison_markdown(results, edge_plan.joint_names)
    assert "| best effort (ftp) |" in table and "max velocity jump [rad/s]" in table


def test_compare_measures_what_verify_measures(
    edge_plan: ftp.Plan, edge_check: ftp.Verification, edge_comparison: list[MethodResult]
) -> None:
    """Same trajectory, same instants (the certification's): the same shares as ``ftp verify``."""
    row = edge_comparison[1]
    assert row.method == BEST_EFFORT and row.verification is not None
    rates = edge_plan.problem.failure_rates
    np.testing.assert_array_equal(row.verification.failure_times, edge_check.failure_times)
    np.testing.assert_array_equal(row.verification.tolerated, edge_check.tolerated)
    assert row.tolerated_fraction == edge_check.tolerated_share(rates)
    assert row.per_joint() == [float(x) for x in edge_check.per_joint_share()]
    # every baseline at the same instants too
    for baseline in edge_comparison[2:]:
        assert baseline.verification is not None
        np.testing.assert_array_equal(
            baseline.verification.failure_times, certification_instants(edge_plan.times)
        )
    # non-vacuity: at the planner steps only (compare's old instants) the share differs
    assert edge_plan.trajectory is not None
    at_steps = verify_trajectory(edge_plan.problem, edge_plan.times, edge_plan.trajectory)
    assert at_steps.tolerated_share(rates) != edge_check.tolerated_share(rates)
    # the table says at which instants, and what a negative extra path means
    table = comparison_markdown(edge_comparison, edge_plan.joint_names)
    assert f"Failures injected at {len(edge_check.failure_times)} instants per joint" in table
    assert "as ftp verify" in table and "negative when the arm" in table


def test_failure_rates_weigh_the_choice(edge_plan: ftp.Plan) -> None:
    """Optimal for its own rates: no better under them than the other rates' choice."""
    problem, sets = edge_plan.problem, edge_plan.sets
    tilted = np.array([1.0, 1.0, 20.0]) / 22.0
    heavy = most_tolerant(problem, sets, tilted)
    equal = most_tolerant(problem, sets)
    assert heavy is not None and equal is not None
    assert heavy.prediction.predicted_tolerated == pytest.approx(
        tilted @ heavy.prediction.per_joint
    )
    assert tilted @ heavy.prediction.per_joint >= tilted @ equal.prediction.per_joint - 1e-12
    third = np.ones(3) / 3
    assert third @ equal.prediction.per_joint >= third @ heavy.prediction.per_joint - 1e-12


def test_a_fault_tolerant_plan_is_not_changed_by_asking(
    planar_problem: ftp.PlanningProblem, planar_plan: ftp.Plan
) -> None:
    asked = ftp.solve(planar_problem, best_effort=True)
    assert asked.found and asked.best_effort is None
    assert asked.trajectory is not None and planar_plan.trajectory is not None
    np.testing.assert_array_equal(asked.trajectory, planar_plan.trajectory)


# -- the command line -------------------------------------------------------


def test_plan_best_effort_then_verify(edge_file: Path, tmp_path: Path) -> None:
    out = tmp_path / "edge"
    code, stdout, stderr = run_captured(
        ["plan", edge_file, "--out", out, "--best-effort", "-q", "--no-certify"]
    )
    assert code == 3, stderr
    assert "no fault-tolerant trajectory exists" in stderr
    assert "best effort: trajectory.csv is predicted to tolerate" in stdout
    assert (out / "trajectory.csv").is_file() and (out / "best_effort.png").is_file()
    summary = json.loads((out / "summary.json").read_text())
    predicted = summary["predicted_tolerated"]["overall"]

    code, stdout, stderr = run_captured(["verify", out, "-q", "--no-figures"])
    assert code == 4, stderr  # not every failure is tolerated
    assert "predicted" in stdout and "Traceback" not in stderr
    report = json.loads((out / "verify.json").read_text())
    assert report["predicted_tolerated"]["overall"] == pytest.approx(predicted)
    assert abs(report["tolerated_share"]["overall"] - predicted) < 0.05

    # without --best-effort: the verdict alone, no trajectory
    plain = tmp_path / "plain"
    code, _, _ = run_captured(["plan", edge_file, "--out", plain, "-q", "--no-figures"])
    assert code == 3 and not (plain / "trajectory.csv").exists()


def test_a_forged_prediction_is_refused(edge_plan: ftp.Plan, tmp_path: Path) -> None:
    from ftp.results import save_plan

    out = tmp_path / "edge"
    save_plan(edge_plan, out, figures=False)
    summary = json.loads((out / "summary.json").read_text())
    summary["predicted_tolerated"]["overall"] = 2.0
    rewrite_result_file(out, "summary.json", json.dumps(summary).encode())
    code, _, stderr = run_captured(["verify", out, "-q", "--no-figures"])
    assert code == 2
    assert "summary.json" in stderr and "predicted_tolerated" in stderr
    assert len(stderr.strip().splitlines()) == 1


@pytest.mark.parametrize(
    ("table", "expected"),
    [
        ("rate = [1, 2]", "needs one rate per joint, 3 (joint1, joint2, joint3), got 2"),
        ("rate = [1, -1, 1]", "non-negative"),
        ("rate = [0, 0, 0]", "not all zero"),
        ('rate = "equal"', "array of numbers"),
        ("rates = [1, 1, 1]", "unknown key"),
    ],
)
def test_bad_failure_rates_are_refused(tmp_path: Path, table: str, expected: str) -> None:
    task = tmp_path / "rates.toml"
    task.write_text(EDGE_TASK + "[failures]\n" + table + "\n")
    code, _, stderr = run_captured(["info", task])
    assert code == 2
    assert "failures." in stderr and expected in stderr
    assert len(stderr.strip().splitlines()) == 1


def test_failure_rates_travel_with_the_result(edge_file: Path, tmp_path: Path) -> None:
    task = ftp.load_task(edge_file)
    task = replace(task, failure_rates=(1.0, 1.0, 2.0))
    problem = ftp.PlanningProblem.from_task(task)
    np.testing.assert_allclose(problem.failure_rates, [0.25, 0.25, 0.5])
    from ftp.results import task_document

    assert task_document(task)["failures"] == {"rate": [1.0, 1.0, 2.0]}


def test_best_effort_on_a_mesh(tmp_path: Path) -> None:
    """r = 2: the planar 4R on a line to its edge (reach 3 m); smoothing keeps the signature."""
    from ftp.path import PolylinePath

    task = ftp.load_task(ROBOTS.parent / "tasks" / "planar4r.toml")
    path = PolylinePath(np.array([[2.0, 0.8], [2.85, 0.8]]), 4.0, False)
    task = replace(task, path=path, steps=10, obstacles=())
    settings = task.settings.updated(spacing_deg=10.0, method="exact")  # the mesh method
    problem = ftp.PlanningProblem.from_task(task, settings)
    plan = ftp.solve(problem, refine=False, best_effort=True)
    best = plan.best_effort
    assert not plan.found and best is not None
    assert plan.check(problem) == []
    # joint4 (the last) only at the end, the others everywhere
    assert best.per_joint[:3].tolist() == [1.0, 1.0, 1.0] and best.per_joint[3] < 0.2
    check = ftp.verify(plan, certification_instants(plan.times))
    assert abs(check.tolerated_share(best.rates) - best.predicted_tolerated) < 0.05
