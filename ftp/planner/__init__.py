"""The fault-tolerant trajectory planner (paper Section 3)."""

from .graph import Blocking
from .plan import Plan, plan, solve
from .problem import PlanningProblem
from .regions import Region
from .sweep import StepSets

__all__ = ["Plan", "plan", "solve", "PlanningProblem", "Region", "StepSets", "Blocking"]
