"""Planner and executor settings: resolution, tolerances and gains, with their defaults.

Both settings classes validate themselves on construction
(:class:`~ftp.exceptions.InvalidSetting`): every real setting must be a
finite number in its range, every integer setting an integer of at least its
minimum. A task file's ``[planner]`` and ``[controller]`` tables go through
the same checks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import Any

from .exceptions import InvalidSetting

__all__ = ["ControllerSettings", "PlannerSettings", "METHODS"]

#: The planner's methods (``[planner] method``).
METHODS = ("auto", "exact", "sampled")


def _validate(
    settings: Any, minimum: dict[str, float], choices: dict[str, tuple[str, ...]] | None = None
) -> None:
    """Check every field of a settings dataclass against its lower bound.

    Args:
        settings: The dataclass instance.
        minimum: Per integer field, its smallest allowed value; real fields
            (absent here and from ``choices``) must be positive and finite.
        choices: Per text field, its valid values.

    Raises:
        InvalidSetting: Naming the first field out of range.
    """
    for f in fields(settings):
        value = getattr(settings, f.name)
        if choices and f.name in choices:
            if not isinstance(value, str) or value not in choices[f.name]:
                raise InvalidSetting(f.name, value, f"must be one of {', '.join(choices[f.name])}")
            continue
        if f.name in minimum:
            bound = int(minimum[f.name])
            if isinstance(value, bool) or not isinstance(value, int):
                raise InvalidSetting(f.name, value, "must be an integer")
            if value < bound:
                raise InvalidSetting(f.name, value, f"must be at least {bound}")
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InvalidSetting(f.name, value, "must be a number")
        if not (math.isfinite(value) and value > 0):
            raise InvalidSetting(f.name, value, "must be positive and finite")
        object.__setattr__(settings, f.name, float(value))  # spacing_deg = 3 is 3.0


@dataclass(frozen=True)
class PlannerSettings:
    """Knobs of the planner, read from a task file's ``[planner]`` table.

    Attributes:
        spacing_deg: Preimage sample spacing along the self-motion manifold,
            as joint-space arc length [deg].
        substeps: Damped-least-squares sub-steps per path step when tracing an
            alternate trajectory.
        correctors: Most corrector (damped Newton) steps onto the path point
            after the sub-steps; each alternate trajectory stops correcting as
            soon as it lands within 1e-6, so this cap only decides how far
            from the path a trajectory may end and still be corrected onto it.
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
        method: How preimages are represented: ``"exact"`` (traced
            polylines for r = 1, sliced meshes for r = 2), ``"sampled"``
            (postures sampled on the preimage, any r;
            :mod:`ftp.planner.sampled`), or ``"auto"``: exact for r = 1,
            sampled from r = 2 (measured faster with the same verdicts on
            the shipped r = 2 tasks; README "Any redundancy").
        samples: Postures per step N of the sampled method (a refinement
            doubles it).
    """

    spacing_deg: float = 0.5
    substeps: int = 3
    correctors: int = 10
    sigma_min: float = 0.01
    damping: float = 0.01
    seeds: int = 64
    seed: int = 0
    trace_step_deg: float = 2.0
    smoothness: float = 1.0
    margin_deg: float = 10.0
    method: str = "auto"
    samples: int = 120

    def __post_init__(self) -> None:
        _validate(
            self,
            {"substeps": 1, "correctors": 1, "seeds": 1, "seed": 0, "samples": 8},
            {"method": METHODS},
        )

    @classmethod
    def names(cls) -> list[str]:
        """Names of all settings."""
        return [f.name for f in fields(cls)]

    def method_for(self, redundancy: int) -> str:
        """The method that plans redundancy r: ``"exact"`` or ``"sampled"`` (auto: exact for 1)."""
        if self.method != "auto":
            return self.method
        return "exact" if redundancy <= 1 else "sampled"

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

    def __post_init__(self) -> None:
        _validate(self, {})

    @classmethod
    def names(cls) -> list[str]:
        """Names of all settings."""
        return [f.name for f in fields(cls)]

    def updated(self, **changes: Any) -> ControllerSettings:
        """A copy with some settings changed (``None`` values are ignored)."""
        return replace(self, **{k: v for k, v in changes.items() if v is not None})
