"""Shared fixtures: small named problems with known results."""

from __future__ import annotations

from pathlib import Path

import pytest

import ftp

ROOT = Path(__file__).resolve().parent.parent
TASKS = ROOT / "tasks"
ROBOTS = ROOT / "robots"


@pytest.fixture(scope="session")
def planar_task() -> ftp.Task:
    """The paper's Section 5 task (reconstructed path), as shipped."""
    return ftp.load_task(TASKS / "planar3r_paredis.toml")


@pytest.fixture(scope="session")
def planar_problem(planar_task: ftp.Task) -> ftp.PlanningProblem:
    """The demo task with its robot built (once for the session)."""
    return ftp.PlanningProblem.from_task(planar_task)


@pytest.fixture(scope="session")
def planar_plan(planar_problem: ftp.PlanningProblem) -> ftp.Plan:
    """The demo plan at the default resolution (P = 200, 0.5 deg)."""
    return ftp.solve(planar_problem)


@pytest.fixture(scope="session")
def planar_robot(planar_problem: ftp.PlanningProblem) -> ftp.Robot:
    """The planar 3R arm with the task's limits and obstacle."""
    return planar_problem.robot


@pytest.fixture(scope="session")
def rmms_task() -> ftp.Task:
    """The paper's Section 6 task: the 4-DOF RMMS arm of Table 2 on a circle."""
    return ftp.load_task(TASKS / "rmms_circle.toml")


@pytest.fixture(scope="session")
def rmms_problem(rmms_task: ftp.Task) -> ftp.PlanningProblem:
    """The Section 6 task with its robot built (once for the session)."""
    return ftp.PlanningProblem.from_task(rmms_task)


@pytest.fixture(scope="session")
def rmms_plan(rmms_task: ftp.Task) -> ftp.Plan:
    """The RMMS plan at the task's resolution (P = 100); about 7 s, planned once."""
    return ftp.plan(rmms_task)
