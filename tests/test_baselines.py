"""The baselines of the paper's Section 7, on cases with known answers."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, SHIPPED

import ftp
from ftp.angles import wrap
from ftp.baselines import (
    BoxTrajectory,
    PreimageBox,
    bounding_box,
    kfm,
    kfm_ascent,
    kfm_gradient,
    preimage_box,
    pseudo_inverse,
)
from ftp.execution.verification import verify_trajectory
from ftp.planner import PlanningProblem
from ftp.planner.sweep import compute_preimages
from ftp.preimage import KinematicMap


@pytest.fixture(scope="module")
def rmms(rmms_problem: PlanningProblem) -> tuple[ftp.Task, KinematicMap]:
    return rmms_problem.task, rmms_problem.kmap


@pytest.fixture(scope="module")
def rmms_start(rmms_problem: PlanningProblem) -> np.ndarray:
    """A posture of the preimage of p(0) near (-29.3, 56.8, -8.6, 11.6) deg."""
    start = np.deg2rad([-29.3, 56.8, -8.6, 11.6])
    start, _ = ftp.preimage.project(rmms_problem.kmap, start[None], rmms_problem.targets[0])
    return np.asarray(start[0])


@pytest.fixture(scope="module")
def box_trajectory(rmms_problem: PlanningProblem) -> BoxTrajectory:
    return bounding_box(rmms_problem)


def brute_kfm(jacobian: np.ndarray) -> float:
    """min over removed columns of the smallest singular value, by SVD."""
    return min(
        np.linalg.svd(np.delete(jacobian, f, axis=1), compute_uv=False).min()
        for f in range(jacobian.shape[1])
    )


def test_kfm_is_its_definition(
    rmms: tuple[ftp.Task, KinematicMap], rmms_problem: PlanningProblem
) -> None:
    _, kmap = rmms
    robot = rmms_problem.robot
    q = np.random.default_rng(0).uniform(-2.5, 2.5, (40, robot.n))
    values = kfm(kmap, q, np.zeros(3))
    expected = [brute_kfm(robot.task_jacobian(x)) for x in q]
    assert np.allclose(values, expected, atol=1e-10)


def test_kfm_gradient_matches_finite_differences_of_the_definition(
    rmms: tuple[ftp.Task, KinematicMap], rmms_problem: PlanningProblem
) -> None:
    _, kmap = rmms
    robot = rmms_problem.robot
    rng = np.random.default_rng(1)
    for q in rng.uniform(-2.5, 2.5, (10, robot.n)):
        h = 1e-6
        numeric = [
            (brute_kfm(robot.task_jacobian(q + h * e)) - brute_kfm(robot.task_jacobian(q - h * e)))
            / (2 * h)
            for e in np.eye(robot.n)
        ]
        assert np.allclose(kfm_gradient(kmap, q, np.zeros(3)), numeric, atol=1e-5)


def test_kfm_gradient_of_a_batch_is_the_gradient_of_each_posture(
    rmms: tuple[ftp.Task, KinematicMap],
) -> None:
    _, kmap = rmms
    q = np.random.default_rng(2).uniform(-2.5, 2.5, (5, 4))
    batch = kfm_gradient(kmap, q, np.zeros(3))
    assert batch.shape == (5, 4)
    np.testing.assert_allclose(batch, [kfm_gradient(kmap, x, np.zeros(3)) for x in q], atol=1e-12)


def test_preimage_box_contains_every_preimage_posture(
    rmms: tuple[ftp.Task, KinematicMap],
) -> None:
    from dataclasses import replace

    task = replace(rmms[0], steps=20)
    problem = PlanningProblem.from_task(task, task.settings.updated(spacing_deg=1.0))
    box = preimage_box(problem)
    assert isinstance(box, PreimageBox)
    lower, upper, first = box.lower, box.upper, box.first_postures
    for pre in compute_preimages(problem):  # the same seeds: the same preimages
        q = wrap(pre.postures)
        inside = q[problem.robot.within_limits(q)]
        # the intersection box is inside each preimage's box
        assert np.all(inside.min(axis=0) <= lower + 1e-12)
        assert np.all(inside.max(axis=0) >= upper - 1e-12)
    assert np.all(first.min(axis=0) <= lower + 1e-12)


@pytest.mark.parametrize("method", ["pseudo_inverse", "kfm", "bounding_box"])
def test_baselines_follow_the_path_and_are_judged_alike(
    rmms_problem: PlanningProblem,
    rmms_limited_problem: PlanningProblem,
    rmms_start: np.ndarray,
    box_trajectory: BoxTrajectory,
    method: str,
) -> None:
    problem = rmms_problem
    if method == "pseudo_inverse":
        traj, start = pseudo_inverse(problem, rmms_start), rmms_start
    elif method == "kfm":
        traj, start = kfm_ascent(problem, rmms_start), rmms_start
    else:
        traj, start = box_trajectory
    assert traj.shape == (problem.steps, 4)
    np.testing.assert_array_equal(traj[0], start)  # every baseline starts where it says
    for k in range(problem.steps):
        err, _ = problem.kmap.error_and_jacobian(traj[k : k + 1], problem.targets[k])
        assert np.linalg.norm(err) < 1e-3  # on the path, up to the path's end
    # with a 1 rad/s velocity limit the null-space ascents (KFM, the box's start) move
    # faster than that at the start; the pseudo-inverse does not
    # (the nominal run is the point: one failure instant)
    event = verify_trajectory(
        rmms_limited_problem, problem.times, traj, problem.times[:1]
    ).nominal_event
    if method == "pseudo_inverse":
        assert event is None
    else:
        assert event is not None and event.kind == "velocity" and event.time == 0.0
    # failures at every fourth step (docs/comparison.md's shares are at every step and
    # two between, ``ftp compare`` of the shipped task)
    result = verify_trajectory(problem, problem.times, traj, problem.times[::4])
    assert result.nominal_event is None  # the RMMS circle is followed without failure
    assert not result.all_tolerated  # but none of the baselines survives every failure


def test_bounding_box_start_is_on_the_first_preimage_inside_the_box(
    rmms_problem: PlanningProblem, box_trajectory: BoxTrajectory
) -> None:
    box = preimage_box(rmms_problem)
    start = box_trajectory.start
    assert np.any(np.all(box.first_postures == start, axis=1))
    assert np.all((wrap(start) >= box.lower) & (wrap(start) <= box.upper))


def test_kfm_ascent_raises_kfm_over_least_norm(
    rmms: tuple[ftp.Task, KinematicMap], rmms_problem: PlanningProblem, rmms_start: np.ndarray
) -> None:
    _, kmap = rmms
    plain = kfm(kmap, pseudo_inverse(rmms_problem, rmms_start), np.zeros(3))
    ascent = kfm(kmap, kfm_ascent(rmms_problem, rmms_start), np.zeros(3))
    assert ascent[1:].mean() > plain[1:].mean()  # it climbs the measure it is built on


def test_kfm_ascent_with_zero_gain_is_the_pseudo_inverse(
    rmms_problem: PlanningProblem, rmms_start: np.ndarray
) -> None:
    # one integrator: with beta = 0 the drive has no effect, bit for bit
    np.testing.assert_array_equal(
        kfm_ascent(rmms_problem, rmms_start, gain=0.0), pseudo_inverse(rmms_problem, rmms_start)
    )


def test_cli_compare_writes_the_table_and_gates_on_the_planner(tmp_path: Path) -> None:
    from ftp.cli import main

    out = tmp_path / "cmp"
    # the planar task at 20 steps and 4 deg spacing, run at 50 Hz (not 150), 8 instants
    # per joint: the command's table, files and gate, not a shipped figure
    # (docs/comparison.md's tables are ``ftp compare`` of the shipped tasks as shipped)
    shipped = SHIPPED.read_text()
    assert "steps = 200 " in shipped
    small = tmp_path / "planar_small.toml"
    small.write_text(
        shipped.replace("steps = 200 ", "steps = 20 ").replace(
            '"../robots/', f'"{ROOT.as_posix()}/robots/'
        )
        + "[planner]\nspacing_deg = 4.0\n[controller]\nrate_hz = 50.0\n"
    )
    task = str(small)
    assert main(["compare", task, "--out", str(out), "-q", "--instants", "8"]) == 0
    table = (out / "compare.md").read_text()
    assert "| global planner (ftp) | 100.0 |" in table
    assert "Failures injected at 8 instants per joint (given)" in table
    rows = (out / "compare.csv").read_text().splitlines()
    assert len(rows) == 5 and rows[0].startswith("method,tolerated [%]")
    shares = [float(r.split(",")[1]) for r in rows[1:]]
    assert shares[0] == 100.0 and min(shares[1:]) < 100.0
    header = rows[0].split(",")
    jumps = header.index("max velocity jump [rad/s]")
    assert header[jumps : jumps + 5] == [
        "max velocity jump [rad/s]",
        "median extra path (tolerated) [rad]",
        "min sigma_min after failure (tolerated) [m/rad]",
        "min clearance after failure (tolerated) [m]",
        "min limit distance after failure (tolerated) [deg]",
    ]
    for row in rows[1:]:
        cells = row.split(",")
        assert len(cells) == len(header)
        assert float(cells[jumps]) > 0  # every method's failures make the arm jump
    assert (out / "compare.png").stat().st_size > 10_000
    assert main(["compare", str(tmp_path / "missing.toml"), "--out", str(out)]) == 2
    assert main(["compare", task, "--out", str(tmp_path / "none"), "--instants", "0"]) == 2
    assert not (tmp_path / "none").exists()  # refused before any work


def test_figure14_search_on_the_rmms_table(
    rmms: tuple[ftp.Task, KinematicMap], rmms_problem: PlanningProblem
) -> None:
    from ftp.baselines import figure14_search

    task, kmap = rmms
    p2 = np.array([0.895, 0.331, 0.783])
    results = figure14_search(rmms_problem, p2, samples=60)
    assert len(results) > 20  # postures of p1 inside the p1/p2 boxes exist
    for r in results:
        err, _ = kmap.error_and_jacobian(r.posture[None], task.path.position(0.0))
        assert np.linalg.norm(err) < 1e-6  # each start is on the preimage of p1
        assert r.reached == (r.event is None)
    # in our reading of Table 2, every such start still reaches p2 with joint 1
    # locked (locked angles -87 to -36 deg): the paper's Figure 14 case does not
    # arise on this circle; docs/comparison.md reports it
    assert all(r.reached for r in results)
    by_name = figure14_search(rmms_problem, p2, joint="joint1", samples=5)
    assert [r.error_at_target for r in by_name] == [
        r.error_at_target for r in figure14_search(rmms_problem, p2, joint=0, samples=5)
    ]
