"""Shared fixtures (small named problems with known results) and test helpers.

Test modules import the helpers by name (``from conftest import ROOT, run``):
the checkout's folders, the command line run in-process, and an independent
angle wrap for oracles.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import ftp  # first: it sets OMP_WAIT_POLICY before Pinocchio loads libgomp (ftp/__init__.py)

# isort: split
import numpy as np
import pinocchio as pin
import pytest

from ftp.cli import main
from ftp.execution.control import Execution, Executor, Failure, JointReference
from ftp.execution.resolution import DampedLeastSquares

ROOT = Path(__file__).resolve().parent.parent
TASKS = ROOT / "tasks"
ROBOTS = ROOT / "robots"
SHIPPED = TASKS / "planar3r_paredis.toml"

# computed self-collision pairs are cached per robot: the suite's go to a
# temporary folder of its own (inherited by subprocesses), never ~/.cache
os.environ.setdefault("FTP_CACHE_DIR", tempfile.mkdtemp(prefix="ftp-test-cache-"))


def run(argv: Sequence[str]) -> int:
    """``ftp.cli.main`` in-process; argparse errors (SystemExit) become the code."""
    try:
        return main([str(a) for a in argv])
    except SystemExit as exc:
        return int(exc.code) if isinstance(exc.code, int) else 1


def run_captured(argv: Sequence[str]) -> tuple[int, str, str]:
    """:func:`run` with standard output and error captured: ``(code, out, err)``."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = run(argv)
    return code, out.getvalue(), err.getvalue()


def stderr_lines(text: str) -> list[str]:
    """The non-blank lines of a stream's text."""
    return [line for line in text.splitlines() if line.strip()]


def rewrite_result_file(out: Path, name: str, content: bytes) -> None:
    """Replace one file of a result directory and update ``manifest.json`` to match.

    The edit a careful hand would make: the manifest stays consistent, so only
    the file's own checks (and what verification makes of it) can object.
    """
    from ftp.io import sha256_hex

    (out / name).write_bytes(content)
    manifest = json.loads((out / "manifest.json").read_text())
    manifest["files"][name] = {"sha256": sha256_hex(content), "bytes": len(content)}
    (out / "manifest.json").write_text(json.dumps(manifest, indent=2) + "\n")


def trajectory_csv(times: np.ndarray, trajectory: np.ndarray, names: Sequence[str]) -> bytes:
    """``trajectory.csv`` bytes as ``ftp plan`` writes them."""
    from ftp.io import csv_bytes

    return csv_bytes(["t", *names], np.column_stack([times, trajectory]))


def document_paths(value: Any, prefix: tuple[Any, ...] = ()) -> Iterator[tuple[Any, ...]]:
    """Every key path into a parsed TOML document (tables and arrays), for fuzzers."""
    if isinstance(value, dict):
        for k, v in value.items():
            yield (*prefix, k)
            yield from document_paths(v, (*prefix, k))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield (*prefix, i)
            yield from document_paths(v, (*prefix, i))


def document_copy(value: Any) -> Any:
    """A deep copy of a parsed TOML document (tables and arrays copied, scalars shared)."""
    if isinstance(value, dict):
        return {k: document_copy(v) for k, v in value.items()}
    if isinstance(value, list):
        return [document_copy(v) for v in value]
    return value


def document_toml(document: dict[str, Any]) -> str:
    """A parsed document written back as TOML, every value inline (strings escaped)."""

    def value(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, float):
            if math.isnan(v):
                return "nan"
            return ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
        if isinstance(v, int):
            return str(v)
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{" + ", ".join(f"{key(k)} = {value(x)}" for k, x in v.items()) + "}"
        return key(v)

    def key(k: Any) -> str:
        return '"' + str(k).encode("unicode_escape").decode().replace('"', '\\"') + '"'

    return "\n".join(f"{key(k)} = {value(v)}" for k, v in document.items()) + "\n"


def executor_run(
    problem: ftp.PlanningProblem,
    times: np.ndarray,
    trajectory: np.ndarray,
    failure: Failure | None,
    controller: ftp.ControllerSettings | None = None,
) -> Execution:
    """The eq. (8) executor's run of a trajectory with one failure, or none (the nominal run).

    The task's arm, path, damping and controller settings (``controller``
    replaces the latter), as ``ftp verify`` builds its executor; for one
    (joint, instant) lock, ``plan.recovery`` gives the run.
    """
    task = problem.task
    controller = controller or task.controller
    law = DampedLeastSquares.from_settings(task.settings, controller)
    executor = Executor(problem.robot, task.path, law, controller.rate_hz)
    return executor.run(JointReference(times, trajectory), [failure])


def wrap(x: np.ndarray) -> np.ndarray:
    """Angles wrapped to (-pi, pi] by atan2: independent of ``ftp.angles.wrap``."""
    return np.arctan2(np.sin(x), np.cos(x))


def hand_ratios(times: np.ndarray, postures: np.ndarray, limit_rad_s: np.ndarray) -> np.ndarray:
    """|d theta / dt| / v of every interval (K - 1, n), by loops (independent of ftp)."""
    out = np.zeros((len(times) - 1, postures.shape[1]))
    for k in range(len(times) - 1):
        for j in range(postures.shape[1]):
            delta = math.atan2(
                math.sin(postures[k + 1, j] - postures[k, j]),
                math.cos(postures[k + 1, j] - postures[k, j]),
            )
            out[k, j] = abs(delta) / (times[k + 1] - times[k]) / limit_rad_s[j]
    return out


@pytest.fixture(scope="session")
def planar_task() -> ftp.Task:
    """The paper's Section 5 task (reconstructed path), as shipped."""
    return ftp.load_task(TASKS / "planar3r_paredis.toml")


@pytest.fixture(scope="session")
def planar_problem(planar_task: ftp.Task) -> ftp.PlanningProblem:
    """The demo task with its robot built (once for the session)."""
    return ftp.PlanningProblem.from_task(planar_task)


@pytest.fixture(scope="session")
def planar_plan(planar_problem: ftp.PlanningProblem) -> ftp.Plan:
    """The demo plan at the default resolution (P = 200, 0.5 deg)."""
    return ftp.solve(planar_problem)


@pytest.fixture(scope="session")
def planar_robot(planar_problem: ftp.PlanningProblem) -> ftp.Robot:
    """The planar 3R arm with the task's limits and obstacle."""
    return planar_problem.robot


@pytest.fixture(scope="session")
def rmms_task() -> ftp.Task:
    """The paper's Section 6 task: the 4-DOF RMMS arm of Table 2 on a circle."""
    return ftp.load_task(TASKS / "rmms_circle.toml")


@pytest.fixture(scope="session")
def rmms_problem(rmms_task: ftp.Task) -> ftp.PlanningProblem:
    """The Section 6 task with its robot built (once for the session)."""
    return ftp.PlanningProblem.from_task(rmms_task)


@pytest.fixture(scope="session")
def rmms_limited_problem(rmms_task: ftp.Task) -> ftp.PlanningProblem:
    """The Section 6 task with a 1 rad/s velocity limit on every joint.

    The paper gives the RMMS no velocity limits (its URDF says none); the checks
    of the ``velocity`` event on trajectories nobody planned for a limit use this.
    """
    from dataclasses import replace

    return ftp.PlanningProblem.from_task(replace(rmms_task, velocity_limit=np.array([1.0])))


@pytest.fixture(scope="session")
def rmms_plan(rmms_task: ftp.Task) -> ftp.Plan:
    """The RMMS plan at the task's resolution (P = 100); about 7 s, planned once."""
    return ftp.plan(rmms_task)


def pin_reference(
    model: pin.Model, frame: str, q_batch: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Tip positions (N, 3), rotations (N, 3, 3), world-aligned Jacobians (N, 6, n): Pinocchio."""
    data = model.createData()
    fid = model.getFrameId(frame)
    pos, rot, jac = [], [], []
    for q in q_batch:
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        pos.append(data.oMf[fid].translation.copy())
        rot.append(data.oMf[fid].rotation.copy())
        jac.append(pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED))
    return np.array(pos), np.array(rot), np.array(jac)


#: A small, fast sweep of the planar 3R task: fewer steps, coarser spacing.
SMALL_PLANAR_SET = '[set]\n"task.steps" = 20\n"planner.spacing_deg" = 4.0\n'


def sweep_file(
    directory: Path, vary: str, fixed: str = SMALL_PLANAR_SET, task: Path = SHIPPED
) -> Path:
    """Write ``directory/sweep.toml``: template ``task``, the ``[set]`` table and ``vary``."""
    path = directory / "sweep.toml"
    path.write_text(f"task = {str(task)!r}\n{fixed}\n{vary}")
    return path


def ftp_command() -> list[str]:
    """The ``ftp`` command of this interpreter, for subprocesses."""
    import sys

    return [sys.executable, "-m", "ftp.cli"]


def subprocess_env() -> dict[str, str]:
    """The environment of an ``ftp`` subprocess: this checkout first on the path."""
    path = os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])
    return {**os.environ, "PYTHONPATH": path}


def geometry_points(shape: Any, rng: np.random.Generator, count: int = 64) -> np.ndarray:
    """Points (K, 3) of a coal shape in its own frame: its extreme points and some inside.

    A mesh or convex set gives its vertices; a box its corners; a sphere,
    cylinder or capsule ``count`` points of its boundary (the farthest from
    any axis lie there). Independent of coal's bounding boxes.
    """
    import coal

    if isinstance(shape, coal.BVHModelBase):
        return np.asarray(shape.vertices())
    if isinstance(shape, coal.ConvexBase):
        return np.asarray(shape.points())
    if isinstance(shape, coal.Box):
        signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
        return signs * np.asarray(shape.halfSide)
    directions = rng.normal(size=(count, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    if isinstance(shape, coal.Sphere):
        return shape.radius * directions
    if isinstance(shape, (coal.Cylinder, coal.Capsule)):
        angle = rng.uniform(0, 2 * np.pi, count)
        z = rng.choice([-1.0, 1.0], count) * shape.halfLength
        rim = np.column_stack([shape.radius * np.cos(angle), shape.radius * np.sin(angle), z])
        if isinstance(shape, coal.Capsule):  # the caps' points beyond the rim
            caps = shape.radius * directions
            caps[:, 2] = np.abs(caps[:, 2]) * np.sign(z) + z
            return np.vstack([rim, caps])
        return rim
    raise AssertionError(f"no points for coal shape {type(shape).__name__}")


def executed_postures(
    problem: ftp.PlanningProblem, plan: ftp.Plan, failures: Sequence[Failure | None]
) -> np.ndarray:
    """The executor's postures (rows, n) of a plan's runs with these failures, run by run."""
    runs = [executor_run(problem, plan.times, plan.trajectory, f).postures for f in failures]
    return np.concatenate([r.reshape(-1, r.shape[-1]) for r in runs])
