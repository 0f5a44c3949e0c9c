"""``map.png``: where the task is fault tolerant, drawn over the sweep's axes.

Each point is coloured by its verdict (FT: a certified fault-tolerant
trajectory; CAND: a candidate, not certified, so not called fault tolerant;
BE: none exists, the best effort's predicted share; NO: not even a failure-free trajectory follows
the path; ERR: the point could not be planned) and labelled
with the tolerated share. Two numeric axes: a grid of cells. One numeric
axis: a bar chart of the share. One axis of 2- or 3-vectors (a placement
such as ``path.center``): a scatter on the table plane (x, y). Anything
else: a bar chart over the point ids. The sweep file's ``[[mark]]`` points
are drawn at their values (stars; a dashed line over one axis).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from .point import PointRow
from .spec import Sweep, SweepPoint

if TYPE_CHECKING:
    from matplotlib.axes import Axes

__all__ = ["sweep_map"]

_COLOURS = {
    "FT": "tab:green",
    "CAND": "tab:olive",
    "BE": "tab:orange",
    "NO": "tab:red",
    "ERR": "tab:gray",
}


def _mark(row: PointRow | None) -> str:
    """FT (certified), CAND (a candidate, not certified), BE (best effort), NO (none), ERR."""
    if row is None or row.found is None:
        return "ERR"
    if row.found:
        return "FT" if row.fault_tolerant else "CAND"
    return "BE" if row.tolerated_share is not None else "NO"


def _share(row: PointRow | None) -> float:
    return np.nan if row is None or row.tolerated_share is None else row.tolerated_share


def _label(value: object) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, list):
        return "(" + ", ".join(_label(v) for v in value) + ")"
    return str(value)


_MEANING = {
    "FT": "FT: certified fault tolerant",
    "CAND": "CAND: candidate, not certified",
    "BE": "BE: none; best effort's share",
    "NO": "NO: not even a failure-free trajectory",
    "ERR": "ERR: not planned (error)",
}


def _legend(ax: Axes, marks: Sequence[str]) -> None:
    from matplotlib.patches import Patch

    shown = [m for m in _COLOURS if m in marks]
    handles = [Patch(facecolor=_COLOURS[m], edgecolor="black", label=_MEANING[m]) for m in shown]
    ax.legend(handles=handles, fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))


def _position(value: float, values: Sequence[float]) -> float:
    """Where ``value`` falls on an axis drawn at positions 0, 1, ... (linear between values)."""
    order = np.argsort(np.asarray(values, dtype=float))
    return float(np.interp(value, np.asarray(values, dtype=float)[order], order.astype(float)))


def _draw_marks(ax: Axes, sweep: Sweep, grid: bool) -> None:
    """The sweep's ``[[mark]]`` points: at their values (cell positions on a grid or bars)."""
    if not sweep.marks:
        return
    for mark in sweep.marks:
        if grid:
            at = [_position(v, axis.values) for v, axis in zip(mark.at, sweep.axes)]
        else:
            at = list(mark.at)
        if len(at) == 1:
            ax.axvline(at[0], color="black", ls="--", lw=1.2)
            ax.annotate(mark.label, (at[0], 1.11), ha="center", fontsize=8)
            continue
        ax.plot(*at, marker="*", color="black", markersize=14, ls="none")
        ax.annotate(
            mark.label, (at[0], at[1]), xytext=(8, -12), textcoords="offset points", fontsize=8
        )


def sweep_map(sweep: Sweep, points: Sequence[SweepPoint], rows: Sequence[PointRow | None]) -> bytes:
    """The sweep's map as PNG bytes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..viz.figures import figure_png

    axes = sweep.axes
    fig, ax = plt.subplots(figsize=(8.0, 4.8))
    shares = np.array([_share(r) for r in rows])
    marks = [_mark(r) for r in rows]
    name = sweep.template.get("name", "task")
    title = f"{name}: share of single-joint failures tolerated"
    if len(axes) == 2 and axes[0].numeric and axes[1].numeric:
        from matplotlib.colors import ListedColormap

        nx, ny = len(axes[0].values), len(axes[1].values)
        codes = np.array([list(_COLOURS).index(m) for m in marks], dtype=float)
        cmap = ListedColormap(list(_COLOURS.values()))
        grid = codes.reshape(nx, ny).T  # rows: the second axis
        ax.imshow(
            grid, origin="lower", vmin=-0.5, vmax=len(_COLOURS) - 0.5, cmap=cmap, aspect="auto"
        )
        ax.set_xticks(range(nx), [_label(v) for v in axes[0].values])
        ax.set_yticks(range(ny), [_label(v) for v in axes[1].values])
        ax.set_xlabel(axes[0].field)
        ax.set_ylabel(axes[1].field)
        for k, mark in enumerate(marks):
            i, j = divmod(k, ny)
            text = mark if np.isnan(shares[k]) else f"{mark}\n{100 * shares[k]:.1f}%"
            ax.text(i, j, text, ha="center", va="center", color="black", fontsize=8)
        _draw_marks(ax, sweep, grid=True)
        _legend(ax, marks)
    elif len(axes) == 1 and axes[0].planar:
        xy = np.array([[v[0], v[1]] for v in axes[0].values], dtype=float)
        ax.scatter(xy[:, 0], xy[:, 1], c=[_COLOURS[m] for m in marks], s=300, edgecolors="black")
        for k in range(len(xy)):
            if not np.isnan(shares[k]):
                ax.annotate(
                    f"{100 * shares[k]:.1f}%",
                    xy[k],
                    xytext=(0, 14),
                    textcoords="offset points",
                    ha="center",
                    fontsize=8,
                )
        ax.set_xlabel(f"{axes[0].field} x [m]")
        ax.set_ylabel(f"{axes[0].field} y [m]")
        ax.set_aspect("equal", adjustable="datalim")
        _draw_marks(ax, sweep, grid=False)
        _legend(ax, marks)
    else:
        if len(axes) == 1:
            labels = [_label(v) for v in axes[0].values]
            ax.set_xlabel(axes[0].field)
        else:
            labels = [p.id for p in points]
            ax.set_xlabel("point")
        heights = np.nan_to_num(shares)
        ax.bar(range(len(labels)), heights, color=[_COLOURS[m] for m in marks])
        for k, mark in enumerate(marks):
            ax.text(k, heights[k] + 0.02, mark, ha="center", fontsize=8)
        ax.set_xticks(range(len(labels)), labels, rotation=30 if len(labels) > 6 else 0)
        ax.set_ylim(0, 1.15)
        if len(axes) == 1:
            _draw_marks(ax, sweep, grid=True)
        _legend(ax, marks)
        ax.set_ylabel("tolerated share")
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return figure_png(fig)
