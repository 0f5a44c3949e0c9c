"""Certified plans: failure injection between the steps, repair rounds, honest verdicts."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from conftest import SHIPPED, run_captured

import ftp
from ftp import certification
from ftp.execution.verification import Verification
from ftp.planner import Margins
from ftp.planner.sweep import feasible


def test_certification_instants_are_the_steps_and_two_between() -> None:
    times = np.array([0.0, 1.0, 3.0, 6.0])
    instants = certification.certification_instants(times, 3)
    expected = [0.0, 1 / 3, 2 / 3, 1.0, 5 / 3, 7 / 3, 3.0, 4.0, 5.0, 6.0]
    np.testing.assert_allclose(instants, expected, atol=1e-15)
    assert set(times) <= set(instants.tolist())  # every planner step is injected
    assert len(certification.certification_instants(np.linspace(0, 10, 200))) == 3 * 199 + 1


def test_margins_shrink_s_by_their_own_definition(planar_problem: ftp.PlanningProblem) -> None:
    postures = np.random.default_rng(0).uniform(-np.pi, np.pi, (400, 3))
    target = planar_problem.targets[0]
    plain = feasible(planar_problem, postures, target).in_s
    strict = planar_problem.refined(margins=Margins(sigma_factor=2.0, limit_rad=0.1))
    assert strict.resolution == planar_problem.resolution  # margins never change the law
    assert strict.sigma_floor == pytest.approx(2.0 * planar_problem.settings.sigma_min)
    tight = feasible(strict, postures, target).in_s
    assert np.all(tight <= plain)  # a subset
    # independently: the stricter floor and the inner limits, posture by posture
    robot = planar_problem.robot
    _, jac = planar_problem.kmap.error_and_jacobian(postures, target)
    inner = np.all((postures >= robot.lower + 0.1) & (postures <= robot.upper - 0.1), axis=1)
    for j in range(3):
        sigma = np.linalg.svd(np.delete(jac, j, axis=2), compute_uv=False).min(axis=1)
        expected = plain[j] & inner & (sigma >= 2.0 * planar_problem.settings.sigma_min)
        np.testing.assert_array_equal(tight[j], expected)
    assert (plain & ~tight).any()  # the margins do remove postures here


@pytest.mark.parametrize(
    "bad", [dict(sigma_factor=0.5), dict(limit_rad=-0.1), dict(limit_rad=np.nan)]
)
def test_margins_validate(bad: dict[str, float]) -> None:
    with pytest.raises(ftp.FtpError, match="margins"):
        Margins(**bad)


@pytest.fixture(scope="module")
def small_planar(planar_task: ftp.Task) -> ftp.PlanningProblem:
    """The shipped planar task at P = 20, 4 deg spacing, run at 50 Hz (not 150).

    Certification's rules are checked here, not a shipped figure: the injection
    runs a third of the task's control ticks (50 Hz tracks to 2e-4 m, within the
    tolerance; test_golden.py certifies the shipped task as shipped).
    """
    task = replace(planar_task, steps=20, controller=planar_task.controller.updated(rate_hz=50.0))
    return ftp.PlanningProblem.from_task(task, task.settings.updated(spacing_deg=4.0))


def test_a_certified_plan_passed_injection_between_the_steps(
    small_planar: ftp.PlanningProblem,
) -> None:
    result = ftp.certify(small_planar)
    assert result.fault_tolerant and result.certified
    certificate = result.certificate
    assert certificate is not None and certificate.rounds[0].passed
    assert certificate.instants == 3 * (len(small_planar.times) - 1) + 1 == 3 * 19 + 1
    assert certificate.rounds[0].injected == 3 * certificate.instants
    # an independent re-run of the injection at those instants agrees
    instants = certification.certification_instants(small_planar.times)
    check = ftp.execution.verification.verify_trajectory(
        small_planar, result.times, result.trajectory, instants
    )
    assert check.all_tolerated
    assert result.summary()["certified"] is True
    assert result.summary()["certification"]["rounds"][0]["tolerated"] == check.tolerated.size


def test_a_failing_round_is_repaired_with_margins_and_judged_by_the_task_floor(
    small_planar: ftp.PlanningProblem, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The first round's injection is made to report a singularity; the repair must react."""
    real = certification.verify_trajectory
    seen: list[tuple[float, Margins]] = []

    def injected(problem: ftp.PlanningProblem, *args: object, **kwargs: object) -> Verification:
        result = real(problem, *args, **kwargs)  # type: ignore[arg-type]
        seen.append((problem.sigma_floor, problem.margins))
        if len(seen) == 1:  # pretend joint 2 went singular once, between two steps
            event = ftp.execution.verification.Event(
                1.0, "singularity", "sigma_min 0.009 < 0.01 (singular)"
            )
            result.events[(1, 3)] = event
            result.tolerated[1, 3] = False
        return result

    monkeypatch.setattr(certification, "verify_trajectory", injected)
    result = ftp.certify(small_planar)
    certificate = result.certificate
    assert certificate is not None and certificate.certified
    assert [r.passed for r in certificate.rounds] == [False, True]
    assert certificate.rounds[0].kinds == ("singularity",)
    assert "joint2 failing at t* =" in certificate.rounds[0].first_events[0]
    assert certificate.rounds[1].margins.sigma_factor == pytest.approx(1.5)  # repaired
    assert result.problem.margins.sigma_factor == pytest.approx(1.5)  # the plan kept
    # every round is judged by the task's own floor, never the round's margins
    assert [floor for floor, _ in seen] == [small_planar.settings.sigma_min] * 2
    assert all(m == Margins() for _, m in seen)


def test_uncertifiable_trajectory_is_kept_and_says_so(
    small_planar: ftp.PlanningProblem, monkeypatch: pytest.MonkeyPatch
) -> None:
    real = certification.verify_trajectory

    def always_fails(problem: ftp.PlanningProblem, *args: object, **kwargs: object) -> Verification:
        result = real(problem, *args, **kwargs)  # type: ignore[arg-type]
        result.events[(0, 0)] = ftp.execution.verification.Event(0.0, "collision", "a link touches")
        result.tolerated[0, 0] = False
        return result

    monkeypatch.setattr(certification, "verify_trajectory", always_fails)
    result = ftp.certify(small_planar, max_rounds=2)
    assert result.found and not result.certified and not result.fault_tolerant
    assert result.certificate is not None and len(result.certificate.rounds) == 2
    # a collision refines the resolution: substeps doubled, spacing finer
    assert result.certificate.rounds[1].substeps == 2 * small_planar.settings.substeps
    assert result.certificate.rounds[1].spacing_deg < small_planar.settings.spacing_deg


def test_cli_plan_certifies_and_no_certify_says_so(tmp_path: Path) -> None:
    args = ["plan", SHIPPED, "--steps", "20", "--spacing", "4.0", "--no-figures", "-q"]
    code, out, _ = run_captured([*args, "--out", tmp_path / "certified"])
    assert code == 0
    assert "certified = true" in out
    summary = json.loads((tmp_path / "certified" / "summary.json").read_text())
    assert summary["certified"] is True and summary["certification"]["rounds"][0]["passed"]
    code, out, _ = run_captured([*args, "--out", tmp_path / "quick", "--no-certify"])
    assert code == 0 and "not certified" in out
    summary = json.loads((tmp_path / "quick" / "summary.json").read_text())
    assert summary["certified"] is False and summary["certification"] is None


@pytest.mark.parametrize("bad", [dict(max_rounds=0), dict(instants_per_step=0)])
def test_certify_refuses_no_rounds_or_no_instants(
    small_planar: ftp.PlanningProblem, bad: dict[str, int]
) -> None:
    with pytest.raises(ftp.FtpError, match="certify needs"):
        ftp.certify(small_planar, **bad)


def test_whole_number_spacing_refines_to_half() -> None:
    from ftp.planner.plan import refined_settings

    settings = ftp.PlannerSettings(spacing_deg=3)  # as a task file gives it
    assert isinstance(settings.spacing_deg, float)
    assert refined_settings(settings).spacing_deg == 1.5
    assert refined_settings(ftp.PlannerSettings(spacing_deg=1)).spacing_deg == 0.5
