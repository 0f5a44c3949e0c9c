"""Matplotlib figures of a failure-injection verification.

Also the paper's Figures 12 (joint trajectories before and after a failure)
and 13 (the end-effector position error).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure

from ..execution.control import Execution, Failure, JointReference
from ..execution.verification import Verification
from .figures import figure_png

__all__ = [
    "figure_error_over_time",
    "figure_tolerated",
    "figure_failure_joints",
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


def figure_failure_joints(
    run: Execution, reference: JointReference, failure: Failure, joint_names: Sequence[str]
) -> Figure:
    """Figure 12: joint angles before and after a failure, and the planned ones."""
    n = run.postures.shape[2]
    fig, axes = plt.subplots(
        n, 1, figsize=(7, 1.6 * n + 0.6), sharex=True, squeeze=False, constrained_layout=True
    )
    planned = reference.at(run.times)
    axes_list = list(axes[:, 0])
    for j, ax in enumerate(axes_list):
        ax.plot(run.times, np.rad2deg(planned[:, j]), "k:", lw=1.2, label="fault-tolerant plan")
        ax.plot(run.times, np.rad2deg(np.unwrap(run.postures[0, :, j])), lw=1.4, label="executed")
        ax.axvline(failure.time, color="r", lw=0.8)
        ax.set_ylabel(f"{joint_names[j]} [deg]")
    axes_list[0].legend(fontsize=8)
    axes_list[-1].set_xlabel("t [s]")
    name = joint_names[failure.resolved(joint_names).joint]
    fig.suptitle(f"{name} fails at t = {failure.time:g} s ({run.rate_hz:g} Hz)")
    return fig


def figure_failure_error(run: Execution, failure: Failure, joint_names: Sequence[str]) -> Figure:
    """Figure 13: end-effector position error before and after the failure."""
    fig, ax = plt.subplots(figsize=(7, 3), constrained_layout=True)
    ax.plot(run.times, run.position_error[0] * 1e3)
    name = joint_names[failure.resolved(joint_names).joint]
    ax.axvline(failure.time, color="r", lw=0.8, label=f"{name} fails")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("position error [mm]")
    ax.set_title(
        f"max error {run.position_error[0].max():.2e} m at {run.rate_hz:g} Hz "
        f"(max {run.position_error[0, run.times >= failure.time].max(initial=0):.2e} m after)"
    )
    ax.legend(fontsize=8)
    return fig


def verification_figures(
    result: Verification, showcase: tuple[Execution, Failure] | None = None
) -> dict[str, bytes]:
    """All verification figures as PNG bytes, by file name."""
    files = {
        "verify_errors.png": figure_png(figure_error_over_time(result)),
        "verify_tolerated.png": figure_png(figure_tolerated(result)),
    }
    if showcase is not None and result.reference is not None:
        run, failure = showcase
        names = result.joint_names
        files["failure_joints.png"] = figure_png(
            figure_failure_joints(run, result.reference, failure, names)
        )
        files["failure_error.png"] = figure_png(figure_failure_error(run, failure, names))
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
