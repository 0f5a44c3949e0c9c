"""The fault-tolerant trajectory planner (paper Section 3)."""

from ..exceptions import BudgetExceeded
from .budget import Budget
from .certificate import Certificate, CertificationRound
from .plan import Plan, PlanObserver, solve
from .problem import Margins, PlanningProblem
from .regions import Region
from .sweep import StepSets
from .verdict import Blocking

__all__ = [
    "Plan",
    "PlanObserver",
    "solve",
    "PlanningProblem",
    "Margins",
    "Budget",
    "BudgetExceeded",
    "Certificate",
    "CertificationRound",
    "Region",
    "StepSets",
    "Blocking",
]
