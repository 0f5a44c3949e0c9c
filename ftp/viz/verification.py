"""Matplotlib figures of a failure-injection verification.

Also one failure's run, a :class:`~ftp.execution.recovery.Recovery`
(``plan.recovery(joint, t)``, ``ftp verify``'s run for that failure): the
paper's Figures 12 (joint trajectories before and after a failure) and 13 (the
end-effector position error), and the joint velocities against their limits.
"""

from __future__ import annotations

from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure

from ..execution.control import JointReference
from ..execution.recovery import Recovery
from ..execution.verification import Verification
from .figures import figure_png

__all__ = [
    "figure_error_over_time",
    "figure_tolerated",
    "figure_failure_joints",
    "figure_failure_velocities",
    "figure_failure_error",
    "verification_figures",
    "figure_comparison",
]

_FLOOR = 1e-9  # [m] floor of the logarithmic error axes


def figure_error_over_time(result: Verification) -> Figure:
    """Position error over time: per joint, the envelope over all failure instants."""
    fig, ax = plt.subplots(figsize=(8, 4), constrained_layout=True)
    for j, name in enumerate(result.joint_names):
        curves = result.error_curves[j]
        ax.semilogy(result.times, np.maximum(curves.max(axis=0), _FLOOR), label=f"{name} fails")
    ax.semilogy(
        result.times,
        np.maximum(result.nominal.position_error[0], _FLOOR),
        "k:",
        label="no failure",
    )
    ax.axhline(result.tolerance, color="r", lw=0.8, ls="--", label="tolerance")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("position error [m] (max over failure instants)")
    ax.set_title(
        f"{result.task_name}: {result.tolerated.size} failures at {result.rate_hz:g} Hz, "
        f"max error {result.max_error:.2e} m"
    )
    ax.legend(fontsize=8, loc="upper left")
    return fig


def figure_tolerated(result: Verification) -> Figure:
    """Which (joint, failure instant) pairs were tolerated (green) or not (red)."""
    fig, ax = plt.subplots(
        figsize=(8, 1.2 + 0.5 * len(result.joint_names)), constrained_layout=True
    )
    times = result.failure_times
    edges = np.concatenate(
        [[times[0]], (times[1:] + times[:-1]) / 2, [times[-1]]]
        if len(times) > 1
        else [times, times + 1]
    )
    ax.pcolormesh(
        edges,
        np.arange(len(result.joint_names) + 1),
        result.tolerated.astype(float),
        cmap=ListedColormap(["#d62728", "#2ca02c"]),
        vmin=0,
        vmax=1,
    )
    ax.set_yticks(np.arange(len(result.joint_names)) + 0.5, result.joint_names)
    ax.set_xlabel("failure instant t* [s]")
    ax.set_title(
        f"tolerated (green) / not tolerated (red): {int(result.tolerated.sum())} of "
        f"{result.tolerated.size}"
    )
    return fig


def _mark_lock(ax: Any, recovery: Recovery, label: bool = False) -> None:
    """The lock instant :math:`t^*` (solid red) and the first event's instant (dotted), if any."""
    ax.axvline(
        recovery.failure_time,
        color="r",
        lw=0.8,
        label=f"{recovery.joint} locks" if label else None,
    )
    if recovery.event is not None:
        ax.axvline(
            recovery.event.time,
            color="m",
            lw=0.8,
            ls=":",
            label=f"first event: {recovery.event.kind}" if label else None,
        )


def _title(recovery: Recovery) -> str:
    verdict = "completes" if recovery.completes else "does not complete"
    return (
        f"{recovery.joint} locks at t = {recovery.failure_time:g} s: {verdict} "
        f"({recovery.rate_hz:g} Hz)"
    )


def figure_failure_joints(recovery: Recovery, reference: JointReference | None = None) -> Figure:
    """Figure 12: the joint angles of a recovery run, and the planned ones.

    One panel per joint (its URDF name): the run's postures [deg] (solid), the
    planned trajectory as the executor follows it (dotted, when ``reference``
    is given), the lock instant :math:`t^*` (red) and the run's first event
    (dotted magenta), if any.

    Args:
        recovery: The run (:meth:`ftp.Plan.recovery`).
        reference: The planned trajectory, drawn at the run's instants.
    """
    n = len(recovery.joint_names)
    fig, axes = plt.subplots(
        n, 1, figsize=(7, 1.6 * n + 0.6), sharex=True, squeeze=False, constrained_layout=True
    )
    planned = None if reference is None else reference.at(recovery.times)
    axes_list = list(axes[:, 0])
    for j, ax in enumerate(axes_list):
        ax.plot(recovery.times, np.rad2deg(recovery.postures[:, j]), lw=1.4, label="executed")
        if planned is not None:
            ax.plot(
                recovery.times, np.rad2deg(planned[:, j]), "k:", lw=1.2, label="fault-tolerant plan"
            )
        _mark_lock(ax, recovery)
        ax.set_ylabel(f"{recovery.joint_names[j]} [deg]")
    axes_list[0].legend(fontsize=8)
    axes_list[-1].set_xlabel("t [s]")
    fig.suptitle(_title(recovery))
    return fig


def figure_failure_velocities(recovery: Recovery) -> Figure:
    r"""The joint velocities a recovery run held, against the velocity limits.

    One panel per joint (its URDF name): the velocity held from each tick
    [deg/s] drawn as steps (it is constant over the control period that
    follows the tick), :math:`\pm v_j` as dashed lines for a joint with a
    limit (none for ``inf``), the lock instant and the first event.
    """
    n = len(recovery.joint_names)
    fig, axes = plt.subplots(
        n, 1, figsize=(7, 1.6 * n + 0.6), sharex=True, squeeze=False, constrained_layout=True
    )
    axes_list = list(axes[:, 0])
    for j, ax in enumerate(axes_list):
        velocities = np.rad2deg(recovery.velocities[:, j])
        ax.step(recovery.times, velocities, where="post", lw=1.2, label="held")
        limit = float(recovery.velocity_limit[j])
        if np.isfinite(limit):
            for sign in (1.0, -1.0):
                ax.axhline(
                    sign * np.rad2deg(limit),
                    color="k",
                    lw=0.8,
                    ls="--",
                    label="velocity limit" if sign > 0 else None,
                )
        _mark_lock(ax, recovery)
        ax.set_ylabel(f"{recovery.joint_names[j]} [deg/s]")
    axes_list[0].legend(fontsize=8)
    axes_list[-1].set_xlabel("t [s]")
    fig.suptitle(_title(recovery))
    return fig


def figure_failure_error(recovery: Recovery) -> Figure:
    """Figure 13: the end-effector position error of a recovery run, against the tolerance.

    The error [mm] per tick, the tolerance (dashed), the lock instant
    :math:`t^*` (red) and the first event (dotted magenta), if any.
    """
    fig, ax = plt.subplots(figsize=(7, 3), constrained_layout=True)
    ax.plot(recovery.times, recovery.position_error * 1e3, label="position error")
    ax.axhline(recovery.tolerance * 1e3, color="k", lw=0.8, ls="--", label="tolerance")
    _mark_lock(ax, recovery, label=True)
    after = recovery.position_error[recovery.times >= recovery.failure_time]
    ax.set_xlabel("t [s]")
    ax.set_ylabel("position error [mm]")
    ax.set_title(
        f"{_title(recovery)}\nmax error {recovery.max_position_error:.2e} m "
        f"({after.max(initial=0):.2e} m after the lock)",
        fontsize=10,
    )
    ax.legend(fontsize=8)
    return fig


def verification_figures(
    result: Verification, showcase: Recovery | None = None
) -> dict[str, bytes]:
    """All verification figures as PNG bytes, by file name.

    Args:
        result: The verification.
        showcase: One failure's run (``ftp verify --show``), drawn in
            ``failure_joints.png``, ``failure_velocities.png`` and
            ``failure_error.png``.
    """
    files = {
        "verify_errors.png": figure_png(figure_error_over_time(result)),
        "verify_tolerated.png": figure_png(figure_tolerated(result)),
    }
    if showcase is not None:
        files["failure_joints.png"] = figure_png(figure_failure_joints(showcase, result.reference))
        files["failure_velocities.png"] = figure_png(figure_failure_velocities(showcase))
        files["failure_error.png"] = figure_png(figure_failure_error(showcase))
    return files


def figure_comparison(results: list[Any], joint_names: list[str]) -> Figure:
    """Bar chart of the share of failures each method tolerates, overall and per joint."""
    fig, ax = plt.subplots(figsize=(8, 3.8), constrained_layout=True)
    groups = ["all", *joint_names]
    width = 0.8 / max(len(results), 1)
    for i, r in enumerate(results):
        shares = [r.tolerated_fraction, *(r.per_joint() or [0.0] * len(joint_names))]
        x = np.arange(len(groups)) + (i - (len(results) - 1) / 2) * width
        ax.bar(x, np.array(shares) * 100, width, label=r.method)
    ax.set_xticks(np.arange(len(groups)), groups)
    ax.set_ylabel("failures tolerated [%]")
    ax.set_ylim(0, 105)
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title("the same failure injection for every method", fontsize=10)
    return fig
