"""Visualisation: matplotlib figures of plans (meshcat viewer to come)."""

from .figures import (
    figure_acceptable_set,
    figure_graph,
    figure_joint_trajectories,
    figure_tolerant_sets,
    plan_figures,
)

__all__ = [
    "figure_tolerant_sets",
    "figure_acceptable_set",
    "figure_graph",
    "figure_joint_trajectories",
    "plan_figures",
]
