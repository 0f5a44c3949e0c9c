"""ftp: fault-tolerant trajectory planning for redundant robot arms.

Implements Paredis & Khosla, "Fault Tolerant Task Execution through Global
Trajectory Planning" (1996)::

    import ftp
    task = ftp.load_task("tasks/planar3r_paredis.toml")
    plan = ftp.plan(task)
    plan.fault_tolerant, plan.trajectory
    result = ftp.verify(plan)   # every single-joint failure, injected
    result.all_tolerated, result.max_error
"""

from importlib import metadata as _metadata

from .certification import certify, plan
from .exceptions import (
    FrameNotFound,
    FtpError,
    InvalidSetting,
    RobotError,
    ShapeError,
    TaskFileError,
    UnreachablePath,
)
from .loaders import load_example_robot, load_urdf, load_urdf_string, load_xacro
from .planner import Budget, BudgetExceeded, Plan, PlanningProblem, solve
from .robot import Robot
from .settings import ControllerSettings, PlannerSettings
from .task import Task, load_task, parse_task
from .verification import Verification, verify

__version__ = _metadata.version("ftp")  # one version number: pyproject.toml's

__all__ = [
    "__version__",
    "FtpError",
    "TaskFileError",
    "RobotError",
    "FrameNotFound",
    "UnreachablePath",
    "ShapeError",
    "InvalidSetting",
    "Robot",
    "load_example_robot",
    "load_urdf",
    "load_urdf_string",
    "load_xacro",
    "Task",
    "load_task",
    "parse_task",
    "PlannerSettings",
    "ControllerSettings",
    "PlanningProblem",
    "Budget",
    "BudgetExceeded",
    "Plan",
    "plan",
    "certify",
    "solve",
    "verify",
    "Verification",
]
