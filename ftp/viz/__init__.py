"""Visualisation: matplotlib figures of plans and verifications, and a meshcat viewer.

The figures never switch matplotlib's backend: in Jupyter they show inline,
and with no display matplotlib falls back to Agg by itself.
"""

from .figures import (
    figure_acceptable_set,
    figure_graph,
    figure_joint_trajectories,
    figure_tolerant_sets,
    plan_figures,
)
from .viewer import Viewer

__all__ = [
    "Viewer",
    "figure_tolerant_sets",
    "figure_acceptable_set",
    "figure_graph",
    "figure_joint_trajectories",
    "plan_figures",
]
