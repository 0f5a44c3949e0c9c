"""Planner settings: resolution, tolerances and weights, with their defaults."""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Any

__all__ = ["ControllerSettings", "PlannerSettings"]


@dataclass(frozen=True)
class PlannerSettings:
    """Knobs of the planner, read from a task file's ``[planner]`` table.

    Attributes:
        spacing_deg: Preimage sample spacing along the self-motion manifold,
            as joint-space arc length [deg].
        substeps: Damped-least-squares sub-steps per path step when tracing an
            alternate trajectory.
        sigma_min: Singularity margin: floor on the smallest singular value of
            the reduced arm's task Jacobian [m/rad].
        damping: Largest damping of the singularity-robust inverse [m].
        seeds: Random postures used to find every preimage component.
        seed: Seed of the random generator (plans are reproducible).
        trace_step_deg: Step of the tangent continuation that traces a
            component [deg].
        smoothness: Weight of joint motion against boundary margin when the
            trajectory is picked inside the regions.
        margin_deg: Boundary distance beyond which a posture counts as fully
            safe [deg].
    """

    spacing_deg: float = 0.5
    substeps: int = 3
    sigma_min: float = 0.01
    damping: float = 0.01
    seeds: int = 64
    seed: int = 0
    trace_step_deg: float = 2.0
    smoothness: float = 1.0
    margin_deg: float = 10.0

    @classmethod
    def names(cls) -> list[str]:
        """Names of all settings."""
        return [f.name for f in fields(cls)]

    def updated(self, **changes: Any) -> PlannerSettings:
        """A copy with some settings changed (``None`` values are ignored)."""
        return replace(self, **{k: v for k, v in changes.items() if v is not None})


@dataclass(frozen=True)
class ControllerSettings:
    """Knobs of the eq. (8) executor, read from a task file's ``[controller]`` table.

    Attributes:
        rate_hz: Control rate [Hz]; joint velocities are held for one period.
        gain: Task-error gain :math:`\\alpha` [1/s].
        nullspace_gain: Gain :math:`\\beta` pulling toward the planned
            trajectory [1/s].
        position_tolerance: Largest end-effector position error a run may
            show and still count as having followed the path [m].
    """

    rate_hz: float = 150.0
    gain: float = 50.0
    nullspace_gain: float = 5.0
    position_tolerance: float = 1e-3

    @classmethod
    def names(cls) -> list[str]:
        """Names of all settings."""
        return [f.name for f in fields(cls)]

    def updated(self, **changes: Any) -> ControllerSettings:
        """A copy with some settings changed (``None`` values are ignored)."""
        return replace(self, **{k: v for k, v in changes.items() if v is not None})
