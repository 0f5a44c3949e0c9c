"""Matplotlib figures of a plan, after the paper's Figures 5-10.

The (t, alpha) plane unrolls the preimages: abscissa the path time, ordinate
the preimage parameter alpha (arc-length fraction along a component, in
[0, 2 pi); component c is drawn in the band [2 pi c, 2 pi (c + 1))). Colours as
in the paper: dark grey outside S, light grey in S but not tolerant, white
tolerant (or acceptable).
"""

from __future__ import annotations

import io
from collections.abc import Callable
from functools import partial
from typing import Any, cast

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure

from ..angles import wrap
from ..planner import Plan, StepSets
from ..preimage import PreimageMesh

__all__ = [
    "alternate_curves",
    "figure_tolerant_sets",
    "figure_acceptable_set",
    "figure_graph",
    "figure_joint_trajectories",
    "figure_preimage_mesh",
    "figure_set_sizes",
    "figure_best_effort",
    "figure_png",
    "plan_figures",
]

_CMAP = ListedColormap(["#4d4d4d", "#bfbfbf", "#ffffff"])
_BINS = 360


def _status_image(
    plan: Plan, status_of_step: Callable[[StepSets], np.ndarray]
) -> tuple[np.ndarray, int]:
    """Image (bins * components, P) of a per-sample status in {0, 1, 2}."""
    comps = max(s.preimage.n_components for s in plan.sets)
    image = np.full((_BINS * comps, len(plan.sets)), np.nan)
    for k, sets in enumerate(plan.sets):
        pre = sets.preimage
        alpha = pre.parameter
        assert alpha is not None, "the (t, alpha) plane exists for r = 1 only"
        status = status_of_step(sets)
        rows = (alpha / (2 * np.pi) * _BINS).astype(int).clip(0, _BINS - 1)
        rows = rows + _BINS * pre.component_of
        order = np.argsort(rows)
        image[rows[order], k] = status[order]
        # fill bins that no sample hit (coarse sampling) from their neighbour
        col = image[:, k]
        valid = ~np.isnan(col)
        if valid.any():
            idx = np.where(valid, np.arange(len(col)), 0)
            np.maximum.accumulate(idx, out=idx)
            col[~valid] = col[idx[~valid]]
    return image, comps


def _draw_plane(ax: Axes, plan: Plan, image: np.ndarray, comps: int, title: str) -> None:
    t0, t1 = plan.times[0], plan.times[-1]
    ax.imshow(
        image,
        origin="lower",
        aspect="auto",
        cmap=_CMAP,
        vmin=0,
        vmax=2,
        extent=(t0, t1, 0, 2 * np.pi * comps),
        interpolation="nearest",
    )
    ax.set_title(title, fontsize=10)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"preimage parameter $\alpha$ [rad]")
    for c in range(1, comps):
        ax.axhline(2 * np.pi * c, color="k", lw=0.8)


def _tolerant_status(sets: StepSets, joint: int) -> np.ndarray:
    """0 outside S, 1 in S but not tolerant, 2 tolerant to a failure of ``joint``."""
    return np.asarray(sets.in_s[joint].astype(int) + sets.tolerant[joint].astype(int))


def alternate_curves(plan: Plan, joint: int, count: int = 4, step: int = 0) -> np.ndarray:
    """Alternate trajectories on the (t, alpha) plane, as drawn in Figures 5-7.

    From ``count`` postures of step ``step`` spread along the preimage (those
    in S), joint ``joint`` is locked and the reduced arm follows the rest of
    the path with the planner's own resolution law; each landing posture is
    located on the next preimage.

    Returns:
        Alpha (plus component band offset) (count, P); NaN before ``step``
        and after a curve leaves S or the path.
    """
    from ..planner.sweep import trace_alternate

    problem = plan.problem
    sets0 = plan.sets[step]
    alpha0 = sets0.preimage.parameter
    if alpha0 is None:  # no (t, alpha) plane (r = 2)
        return np.full((0, len(plan.times)), np.nan)
    candidates = np.flatnonzero(sets0.in_s[joint])
    if len(candidates) == 0:
        return np.full((0, len(plan.times)), np.nan)
    order = candidates[np.argsort(alpha0[candidates])]
    picks = order[np.linspace(0, len(order) - 1, count + 2).astype(int)[1:-1]]
    q = sets0.preimage.postures[picks]
    locked = np.zeros_like(q, dtype=bool)
    locked[:, joint] = True
    curves = np.full((len(picks), len(plan.times)), np.nan)
    alive = np.ones(len(picks), dtype=bool)
    curves[:, step] = _alpha_on(plan, step, q)
    for k in range(step, len(plan.times) - 1):
        q, ok = trace_alternate(problem, q, locked, k)
        alive &= ok & problem.robot.within_limits(q) & ~problem.robot.world.collisions(q)
        curves[alive, k + 1] = _alpha_on(plan, k + 1, q[alive])
    return curves


def _alpha_on(plan: Plan, k: int, postures: np.ndarray) -> np.ndarray:
    """Alpha (plus component band offset) of postures located on step k's preimage."""
    pre = plan.sets[k].preimage
    alpha = pre.parameter
    assert alpha is not None, "alpha is defined on polylines (r = 1) only"
    if len(postures) == 0:
        return np.empty(0)
    a, b, s, _ = pre.locate(wrap(postures))
    alpha_a, alpha_b = alpha[a], alpha[b].copy()
    alpha_b = np.where(alpha_b < alpha_a - np.pi, alpha_b + 2 * np.pi, alpha_b)
    value = ((1 - s) * alpha_a + s * alpha_b) % (2 * np.pi)
    return np.asarray(value + 2 * np.pi * pre.component_of[a])


def _plot_curve(ax: Axes, times: np.ndarray, alpha: np.ndarray, *args: Any, **kwargs: Any) -> None:
    """Plot alpha(t), broken where it wraps across a band edge."""
    alpha = alpha.copy()
    alpha[1:][np.abs(np.diff(alpha)) > np.pi] = np.nan
    ax.plot(times, alpha, *args, **kwargs)


def figure_tolerant_sets(plan: Plan, curves: int = 4) -> Figure:
    """Figures 5-7: the tolerant set F_j of each joint on the (t, alpha) plane.

    Like the paper, each panel also shows a few alternate trajectories (dotted):
    the joint locked at t = 0 at postures spread along the first preimage.
    """
    n = len(plan.joint_names)
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n, 3.6), sharey=True, squeeze=False)
    for j, name in enumerate(plan.joint_names):
        image, comps = _status_image(plan, partial(_tolerant_status, joint=j))
        ax = axes[0, j]
        _draw_plane(ax, plan, image, comps, f"$F_{j + 1}$: tolerant to a failure of {name}")
        for curve in alternate_curves(plan, j, curves) if curves else []:
            _plot_curve(ax, plan.times, curve, color="#1f4fd8", ls=":", lw=1.2)
    fig.tight_layout()
    return fig


def _trajectory_alpha(plan: Plan) -> np.ndarray:
    """Alpha (plus component band offset) of each trajectory posture."""
    assert plan.trajectory is not None
    return np.concatenate(
        [_alpha_on(plan, k, plan.trajectory[k : k + 1]) for k in range(len(plan.times))]
    )


def _trajectory_kind(plan: Plan) -> str:
    """What the plan's trajectory is called: fault tolerant only once certified."""
    if plan.fault_tolerant:
        return "fault-tolerant"
    return "candidate (not certified)" if plan.found else "best-effort"


def figure_acceptable_set(plan: Plan) -> Figure:
    """Figure 8: the acceptable set A and the chosen trajectory (dashed)."""
    fig, ax = plt.subplots(figsize=(7, 4))
    image, comps = _status_image(
        plan, lambda s: np.where(s.acceptable, 2, np.where(s.in_s.all(axis=0), 1, 0))
    )
    title = "acceptable set $A = \\cap_j F_j$"
    title += "" if plan.found else " (no fault-tolerant trajectory)"
    _draw_plane(ax, plan, image, comps, title)
    if plan.trajectory is not None:
        _plot_curve(
            ax,
            plan.times,
            _trajectory_alpha(plan),
            "k--",
            lw=1.5,
            label=_trajectory_kind(plan) + " trajectory",
        )
        ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    return fig


def figure_graph(plan: Plan) -> Figure:
    """Figure 9: region connectivity graph laid out by step."""
    fig, ax = plt.subplots(figsize=(8, 3.5))
    pos = {}
    for k, regions in enumerate(plan.regions):
        pre = plan.sets[k].preimage
        alpha = pre.parameter
        for r in regions:
            middle = r.samples[r.size // 2]
            if alpha is None:  # no parameter on a mesh: stack by index
                height = float(r.index)
            else:
                height = alpha[middle] + 2 * np.pi * pre.component_of[middle]
            pos[(k, r.index)] = (plan.times[k], height)
    for a, b in plan.graph.edges():
        xa, ya = pos[a]
        xb, yb = pos[b]
        ax.plot([xa, xb], [ya, yb], color="0.6", lw=0.8)
    if pos:
        xs, ys = zip(*pos.values())
        ax.scatter(xs, ys, s=6, color="0.3", zorder=3)
    if plan.region_path:
        xs, ys = zip(*(pos[v] for v in plan.region_path))
        ax.plot(xs, ys, color="C3", lw=2, label="region sequence used")
        ax.legend(loc="lower left", fontsize=8)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"$\alpha$ at the middle of $R_i^{t_k}$ [rad]")
    ax.set_title("connectivity graph of the regions of acceptable postures", fontsize=10)
    fig.tight_layout()
    return fig


def figure_joint_trajectories(plan: Plan) -> Figure:
    """Figure 10: the fault-tolerant trajectory of each joint [deg]."""
    fig, ax = plt.subplots(figsize=(7, 3.6))
    if plan.trajectory is not None:
        for j, name in enumerate(plan.joint_names):
            ax.plot(plan.times, np.rad2deg(plan.trajectory[:, j]), label=name)
        ax.legend(fontsize=8)
    else:
        ax.text(0.5, 0.5, "no fault-tolerant trajectory", ha="center", transform=ax.transAxes)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"$\theta_j$ [deg]")
    kind = "fault-tolerant" if plan.trajectory is None else _trajectory_kind(plan)
    ax.set_title(f"{kind} joint trajectories", fontsize=10)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def figure_png(fig: Figure) -> bytes:
    """The PNG bytes of ``fig`` (110 dpi); the figure is closed.

    Args:
        fig: A Matplotlib figure.

    Returns:
        The encoded PNG image.
    """
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return buf.getvalue()


def figure_preimage_mesh(plan: Plan, step: int = 0) -> Figure:
    """Figure 2: a 3-D projection of the preimage mesh of one step (r = 2).

    The three joints other than the slicing joint are the axes; triangles are
    coloured by membership (green acceptable, orange tolerant to some
    failures only, grey in S but tolerant to none, red outside S). Triangles
    that wrap across the angle seam are left out.
    """
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    sets = plan.sets[step]
    fig = plt.figure(figsize=(6.5, 5.5))
    ax = fig.add_subplot(projection="3d")
    if sets.preimage.parameter is not None:  # a curve (r = 1), not a surface
        ax.text2D(0.5, 0.5, "r = 1: see the (t, alpha) figures", ha="center")
        return fig
    mesh = cast(PreimageMesh, sets.preimage)  # the only kind without a parameter
    axes = [j for j in range(mesh.postures.shape[1]) if j != mesh.slice_joint][:3]
    xyz = np.rad2deg(mesh.postures[:, axes])
    tri = mesh.triangles
    spread = np.ptp(xyz[tri], axis=1).max(axis=1) if len(tri) else np.zeros(0)
    tri = tri[spread < 180.0]
    status = sets.status()
    palette = np.array(["#2ca02c", "#ff9f0e", "#8c8c8c", "#d62728"])
    faces = palette[np.max(status[tri], axis=1)] if len(tri) else []
    ax.add_collection3d(Poly3DCollection(xyz[tri], facecolors=faces, edgecolor="none", alpha=0.9))
    for axis, label in zip("xyz", axes):
        getattr(ax, f"set_{axis}lim")(-180, 180)
        getattr(ax, f"set_{axis}label")(f"{plan.joint_names[label]} [deg]")
    ax.set_title(
        f"preimage of p at t = {plan.times[step]:.2f} s: {mesh.size} vertices, "
        f"{len(mesh.triangles)} triangles, {mesh.n_components} component(s)",
        fontsize=9,
    )
    return fig


def figure_set_sizes(plan: Plan) -> Figure:
    """Share of each step's preimage in F_j and in A (r = 2's stand-in for Figs. 5-8)."""
    fig, ax = plt.subplots(figsize=(7, 3.6))
    share = np.array([s.tolerant.mean(axis=1) for s in plan.sets]).T
    for j, name in enumerate(plan.joint_names):
        ax.plot(plan.times, share[j], lw=1, label=f"$F_{j + 1}$ ({name})")
    ax.plot(plan.times, [s.acceptable.mean() for s in plan.sets], "k", lw=2, label="A")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("share of the preimage")
    ax.set_ylim(0, 1)
    ax.legend(fontsize=8)
    ax.set_title("tolerant sets and acceptable set along the path", fontsize=10)
    fig.tight_layout()
    return fig


def figure_best_effort(plan: Plan) -> Figure:
    """Which failures the best-effort trajectory is predicted to tolerate, joint by time.

    One row per joint (by URDF name, its predicted share in the label): green
    where a failure of that joint at that step is tolerated, red where not.
    """
    best = plan.best_effort
    assert best is not None, "a plan with a best effort"
    n = len(plan.joint_names)
    fig, ax = plt.subplots(figsize=(8, 0.5 * n + 1.4))
    colours = ListedColormap(["#d62728", "#2ca02c"])
    times = plan.times
    edges = np.concatenate([[times[0]], (times[1:] + times[:-1]) / 2, [times[-1]]])
    ax.pcolormesh(
        edges, np.arange(n + 1), best.tolerated.astype(float), cmap=colours, vmin=0, vmax=1
    )
    ax.set_yticks(np.arange(n) + 0.5)
    ax.set_yticklabels(
        [f"{name} ({100 * share:.0f}%)" for name, share in zip(plan.joint_names, best.per_joint)]
    )
    ax.invert_yaxis()
    ax.set_xlabel("failure instant t [s]")
    ax.set_title(
        f"best effort: {100 * best.predicted_tolerated:.1f}% of failures predicted tolerated "
        "(green: tolerated, red: not)",
        fontsize=10,
    )
    fig.tight_layout()
    return fig


def plan_figures(plan: Plan) -> dict[str, bytes]:
    """All figures of a plan as PNG bytes, by file name."""
    figures: dict[str, bytes] = {}
    if plan.sets and plan.sets[0].preimage.parameter is None:  # r >= 2: no (t, alpha) plane
        if isinstance(plan.sets[0].preimage, PreimageMesh):  # not the sampled method's
            figures["preimage_mesh.png"] = figure_png(figure_preimage_mesh(plan))
        figures["set_sizes.png"] = figure_png(figure_set_sizes(plan))
    else:
        figures["tolerant_sets.png"] = figure_png(figure_tolerant_sets(plan))
        figures["acceptable_set.png"] = figure_png(figure_acceptable_set(plan))
    figures["graph.png"] = figure_png(figure_graph(plan))
    figures["joints.png"] = figure_png(figure_joint_trajectories(plan))
    if plan.best_effort is not None:
        figures["best_effort.png"] = figure_png(figure_best_effort(plan))
    return figures
