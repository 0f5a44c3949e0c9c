"""The fault-tolerant trajectory planner (paper Section 3)."""

from .certificate import Certificate, CertificationRound
from .graph import Blocking
from .plan import Plan, PlanObserver, solve
from .problem import Margins, PlanningProblem
from .regions import Region
from .sweep import StepSets

__all__ = [
    "Plan",
    "PlanObserver",
    "solve",
    "PlanningProblem",
    "Margins",
    "Certificate",
    "CertificationRound",
    "Region",
    "StepSets",
    "Blocking",
]
