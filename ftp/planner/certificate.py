"""The record of a certification: which rounds were planned and what failure injection found.

Plain data kept on the :class:`~ftp.Plan` (``plan.certificate``) and written
to ``summary.json``; the procedure that makes it is
:func:`ftp.certification.certify`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .problem import Margins

__all__ = ["Certificate", "CertificationRound"]


@dataclass(frozen=True)
class CertificationRound:
    """One round: plan with some margins and resolution, then inject every failure.

    Attributes:
        margins: The margins of S the round planned with.
        spacing_deg: Preimage spacing of the round [deg].
        substeps: Sub-steps per path step of its alternate trajectories.
        found: Whether the planner found a candidate trajectory.
        injected: Failures injected (joints x instants; 0 without a trajectory).
        tolerated: Failures tolerated.
        nominal_ok: Whether the run without failure passed.
        kinds: Kinds of the first offending events (``tracking``,
            ``joint_limit``, ``collision``, ``singularity``).
        first_events: Up to five of them, one sentence each, joints by name.
        elapsed_s: Wall time of the round [s].
    """

    margins: Margins
    spacing_deg: float
    substeps: int
    found: bool
    injected: int = 0
    tolerated: int = 0
    nominal_ok: bool = True
    kinds: tuple[str, ...] = ()
    first_events: tuple[str, ...] = ()
    elapsed_s: float = 0.0

    @property
    def passed(self) -> bool:
        """Whether the round's trajectory tolerated every injected failure."""
        return self.found and self.nominal_ok and self.tolerated == self.injected

    def summary(self) -> dict[str, Any]:
        """JSON-ready record of the round."""
        return {
            "sigma_factor": self.margins.sigma_factor,
            "limit_margin_deg": float(np.rad2deg(self.margins.limit_rad)),
            "spacing_deg": self.spacing_deg,
            "substeps": self.substeps,
            "found": self.found,
            "injected": self.injected,
            "tolerated": self.tolerated,
            "nominal_ok": self.nominal_ok,
            "passed": self.passed,
            "kinds": list(self.kinds),
            "first_events": list(self.first_events),
            "elapsed_s": round(self.elapsed_s, 3),
        }


@dataclass(frozen=True)
class Certificate:
    """Whether a plan's trajectory passed failure injection, and how it got there.

    Attributes:
        certified: The trajectory kept tolerated every single-joint failure
            injected at every instant (and the run without failure passed).
        rounds: The rounds, in order; the plan's trajectory is the first
            passing round's (the rounds stop there), or the best one when
            none passed.
        instants: Failure instants injected per joint.
        instants_per_step: Instants per planner step interval (the steps
            themselves and ``instants_per_step - 1`` between each pair).
        chosen_round: Index of the round whose trajectory the plan holds.
    """

    certified: bool
    rounds: tuple[CertificationRound, ...]
    instants: int
    instants_per_step: int
    chosen_round: int

    def summary(self) -> dict[str, Any]:
        """JSON-ready record (``summary.json``'s ``certification``)."""
        return {
            "certified": self.certified,
            "instants": self.instants,
            "instants_per_step": self.instants_per_step,
            "chosen_round": self.chosen_round,
            "rounds": [r.summary() for r in self.rounds],
        }
