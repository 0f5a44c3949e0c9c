"""ftp: fault-tolerant trajectory planning for redundant robot arms.

Implements Paredis & Khosla, "Fault Tolerant Task Execution through Global
Trajectory Planning" (1996)::

    import ftp
    task = ftp.load_task("tasks/planar3r_paredis.toml")
    plan = ftp.plan(task)
    plan.fault_tolerant, plan.trajectory
    result = ftp.verify(plan)   # every single-joint failure, injected
    result.all_tolerated, result.max_error

The public names are resolved lazily (PEP 562): ``import ftp`` (and so the
``ftp`` command's ``--help``) loads neither the planner nor Pinocchio, SciPy,
NetworkX or matplotlib; the first use of, e.g., ``ftp.plan`` does.
"""

import os as _os
import typing as _typing
from importlib import import_module as _import_module
from importlib import metadata as _metadata

# Coal's batched checks run on OpenMP threads (Pinocchio's computeCollisionsInParallel);
# by default they spin on the cores after each batch, where the kernels' own threads
# (ftp.kernels.threads) run next (bench/sweep_work.py measures the planar sweep's
# alternate trajectories either way). libgomp reads the setting when
# it is loaded (with Pinocchio), so only before that; a user's own setting stands.
_os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

if _typing.TYPE_CHECKING:  # what mypy and IDEs see; at run time, ``__getattr__`` below
    from .certification import certify
    from .exceptions import (
        BudgetExceeded,
        FrameNotFound,
        FtpError,
        InvalidSetting,
        RobotError,
        ShapeError,
        TaskFileError,
        UnreachablePath,
    )
    from .execution.verification import Verification, verify
    from .model.arm import Arm
    from .model.loaders import load_example_robot, load_urdf, load_urdf_string, load_xacro
    from .model.robot import Robot
    from .pipeline import PlanOptions, plan
    from .planner import Budget, Plan, PlanningProblem, solve
    from .settings import ControllerSettings, PlannerSettings
    from .task import Task, load_task, parse_task

__version__ = _metadata.version("ftp")  # one version number: pyproject.toml's

#: Each public name -> the submodule that defines it (relative to the package).
_LAZY: dict[str, str] = {
    "certify": ".certification",
    "plan": ".pipeline",
    "PlanOptions": ".pipeline",
    "FrameNotFound": ".exceptions",
    "FtpError": ".exceptions",
    "InvalidSetting": ".exceptions",
    "RobotError": ".exceptions",
    "ShapeError": ".exceptions",
    "TaskFileError": ".exceptions",
    "UnreachablePath": ".exceptions",
    "load_example_robot": ".model.loaders",
    "load_urdf": ".model.loaders",
    "load_urdf_string": ".model.loaders",
    "load_xacro": ".model.loaders",
    "Budget": ".planner",
    "BudgetExceeded": ".exceptions",
    "Plan": ".planner",
    "PlanningProblem": ".planner",
    "solve": ".planner",
    "Arm": ".model.arm",
    "Robot": ".model.robot",
    "ControllerSettings": ".settings",
    "PlannerSettings": ".settings",
    "Task": ".task",
    "load_task": ".task",
    "parse_task": ".task",
    "Verification": ".execution.verification",
    "verify": ".execution.verification",
}

__all__ = [
    "__version__",
    "FtpError",
    "TaskFileError",
    "RobotError",
    "FrameNotFound",
    "UnreachablePath",
    "ShapeError",
    "InvalidSetting",
    "Arm",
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
    "PlanOptions",
    "plan",
    "certify",
    "solve",
    "verify",
    "Verification",
]


def __getattr__(name: str) -> _typing.Any:
    """A public name, imported from its submodule on first use and then cached.

    Args:
        name: The attribute asked for.

    Returns:
        The object ``ftp.<submodule>.<name>``.

    Raises:
        AttributeError: ``name`` is not a public name (a submodule not yet
            imported is then found by the import system, as for any package).
    """
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(_import_module(module, __name__), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    """The module's names, the lazy public ones included."""
    return sorted(set(globals()) | set(__all__))
