"""The failure figures drawn from a ``Recovery`` (issue 26): the data drawn is the run's.

Each figure's lines are read back from the matplotlib axes and compared with the
recovery's arrays (postures, velocities, position error), the planned trajectory
with the reference sampled here, the velocity limits and the tolerance with the
values set on the task, and the lock instant with :math:`t^*`. The velocities are
also checked against forward differences of the postures computed here.
"""

from __future__ import annotations

from collections.abc import Iterator

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

import ftp
from ftp.execution.control import JointReference
from ftp.execution.recovery import Recovery, recover_planned
from ftp.execution.verification import verify_trajectory
from ftp.viz.verification import (
    figure_failure_error,
    figure_failure_joints,
    figure_failure_velocities,
    verification_figures,
)

LOCK = ("joint2", 1.0)  # the RMMS arm's second joint locks at t* = 1 s


@pytest.fixture(autouse=True)
def close_figures() -> Iterator[None]:
    yield
    plt.close("all")


@pytest.fixture(scope="module")
def limited(rmms_limited_problem: ftp.PlanningProblem, rmms_plan: ftp.Plan) -> Recovery:
    """The RMMS plan's run with joint2 locking at 1 s, checked against 1 rad/s limits."""
    assert rmms_plan.trajectory is not None
    return recover_planned(rmms_limited_problem, rmms_plan.times, rmms_plan.trajectory, *LOCK)


def vertical_lines(ax: Axes) -> list[float]:
    """The abscissae of the axes' vertical lines (``axvline``)."""
    return [
        float(np.asarray(line.get_xdata())[0])
        for line in ax.get_lines()
        if len(line.get_xdata()) == 2 and np.ptp(np.asarray(line.get_xdata(), dtype=float)) == 0
    ]


def dashed_levels(ax: Axes) -> list[float]:
    """The ordinates of the axes' dashed horizontal lines (``axhline(ls="--")``)."""
    return sorted(
        float(np.asarray(line.get_ydata())[0])
        for line in ax.get_lines()
        if line.get_linestyle() == "--" and np.ptp(np.asarray(line.get_ydata(), dtype=float)) == 0
    )


def first_line(ax: Axes) -> Line2D:
    return ax.get_lines()[0]


def panels(fig: Figure) -> list[Axes]:
    return list(fig.axes)


def test_joint_figure_draws_the_recovery_and_the_plan(
    rmms_plan: ftp.Plan, limited: Recovery
) -> None:
    assert rmms_plan.trajectory is not None
    reference = JointReference(rmms_plan.times, rmms_plan.trajectory)
    fig = figure_failure_joints(limited, reference)
    planned = reference.at(limited.times)
    axes = panels(fig)
    assert len(axes) == 4
    for j, ax in enumerate(axes):
        executed, plan_line = ax.get_lines()[:2]
        assert np.array_equal(executed.get_xdata(), limited.times)
        assert np.array_equal(executed.get_ydata(), np.rad2deg(limited.postures[:, j]))
        assert np.array_equal(plan_line.get_ydata(), np.rad2deg(planned[:, j]))
        assert vertical_lines(ax) == [LOCK[1]]  # the run completes: no event marked
        assert ax.get_ylabel() == f"{limited.joint_names[j]} [deg]"
    assert limited.completes and "joint2 locks at t = 1 s: completes" in fig.get_suptitle()
    # the lock is real: joint2 is still from t* on, and moved before it
    held = np.rad2deg(limited.postures[limited.times >= LOCK[1], 1])
    assert np.ptp(np.asarray(first_line(axes[1]).get_ydata())[limited.times >= LOCK[1]]) == 0
    assert np.ptp(held) == 0 and np.ptp(np.rad2deg(limited.postures[:, 1])) > 1.0
    # without a reference, the run alone
    assert len(figure_failure_joints(limited).axes[0].get_lines()) == 2  # the run, t*


def test_velocity_figure_draws_the_held_velocities_and_the_limits(
    limited: Recovery, rmms_plan: ftp.Plan
) -> None:
    fig = figure_failure_velocities(limited)
    times, postures = limited.times, limited.postures
    by_hand = np.zeros_like(postures)
    for k in range(len(times) - 1):  # the velocity held over each control period
        by_hand[k] = (postures[k + 1] - postures[k]) / (times[k + 1] - times[k])
    limit_deg_s = np.rad2deg(1.0)  # rmms_limited_problem's 1 rad/s on every joint
    for j, ax in enumerate(panels(fig)):
        line = first_line(ax)
        assert line.get_drawstyle() == "steps-post"
        assert np.array_equal(line.get_xdata(), times)
        assert np.array_equal(line.get_ydata(), np.rad2deg(limited.velocities[:, j]))
        np.testing.assert_allclose(line.get_ydata(), np.rad2deg(by_hand[:, j]), rtol=1e-12)
        assert dashed_levels(ax) == pytest.approx([-limit_deg_s, limit_deg_s], rel=1e-12)
        assert vertical_lines(ax) == [LOCK[1]]
        assert ax.get_ylabel() == f"{limited.joint_names[j]} [deg/s]"
    # the locked joint's velocity is 0 from t* on, the others' are not
    after = times >= LOCK[1]
    assert not limited.velocities[after, 1].any() and limited.velocities[after, 0].any()
    # non-vacuity: an arm without limits (the RMMS as shipped) has no dashed line
    free = rmms_plan.recovery(*LOCK)
    assert np.isinf(free.velocity_limit).all()
    assert all(dashed_levels(ax) == [] for ax in figure_failure_velocities(free).axes)


def test_error_figure_draws_the_error_the_tolerance_and_the_lock(limited: Recovery) -> None:
    fig = figure_failure_error(limited)
    (ax,) = panels(fig)
    line = first_line(ax)
    assert np.array_equal(line.get_xdata(), limited.times)
    assert np.array_equal(line.get_ydata(), limited.position_error * 1e3)
    assert dashed_levels(ax) == [pytest.approx(limited.tolerance * 1e3, rel=1e-12)]
    assert vertical_lines(ax) == [LOCK[1]]
    assert limited.max_position_error < limited.tolerance


def test_a_run_that_does_not_complete_has_its_first_event_marked(rmms_plan: ftp.Plan) -> None:
    tight = rmms_plan.task.controller.updated(position_tolerance=1e-7)
    run = rmms_plan.recovery(*LOCK, controller=tight)
    assert run.event is not None and run.event.kind == "tracking"
    first = int(np.argmax(run.position_error > 1e-7))  # the first tick over the tolerance
    assert run.event.time == run.times[first]
    assert run.outcome.startswith(
        f"joint2 locks at t = 1 s: tracking at t = {run.times[first]:g} s"
    )
    for fig in (
        figure_failure_joints(run),
        figure_failure_velocities(run),
        figure_failure_error(run),
    ):
        for ax in fig.axes:
            assert vertical_lines(ax) == [LOCK[1], run.event.time]
        assert "does not complete" in fig.get_suptitle() + fig.axes[0].get_title()


def test_verification_figures_draw_the_showcase(rmms_plan: ftp.Plan, limited: Recovery) -> None:
    assert rmms_plan.trajectory is not None
    result = verify_trajectory(
        rmms_plan.problem, rmms_plan.times, rmms_plan.trajectory, np.array([LOCK[1]])
    )
    files = verification_figures(result, limited)
    assert set(files) == {
        "verify_errors.png",
        "verify_tolerated.png",
        "failure_joints.png",
        "failure_velocities.png",
        "failure_error.png",
    }
    assert all(png[:8] == b"\x89PNG\r\n\x1a\n" for png in files.values())
    assert set(verification_figures(result)) == {"verify_errors.png", "verify_tolerated.png"}
