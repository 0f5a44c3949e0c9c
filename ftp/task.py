"""Task files: the robot, the Cartesian path, the obstacles, limits and settings.

A task file is TOML. The keys below are a user-facing contract::

    name = "planar3r-paredis"
    [robot]
    urdf = "../robots/planar3r.urdf"  # relative to the task file
    # or: model = "panda" (example-robot-data), or: xacro = "..."
    tip = "tip"
    # trusted = true          # full xacro, files anywhere (see loaders)
    # package_dirs = ["..."]  # package directories, relative to the task file
    # srdf = "robot.srdf"     # self-collision pairs (else computed, see self_collision)
    # args = {link3_length = 0.35}  # a xacro file's <xacro:arg> values
    [task]
    space = "xy"        # "xy" | "xyz" | "axis" | "pose" (see ftp.model.task_space)
    duration = 10.0     # [s], or "shortest": the shortest the rate limits allow
    steps = 200         # path discretisation P (optional)
    rpy_deg = [0, 0, 0] # tool orientation for space = "pose" (optional)
    tool_axis = [0, 0, 1]   # for space = "axis": tool axis in the tip frame
    direction = [0, 0, -1]  # and the world direction it must point to
    start = [0, 90, -90]    # the arm's posture at t = 0 [deg] (optional, see ftp.planner.start)
    [path]
    kind = "polyline"   # "polyline" (points, closed) | "circle"
    points = [[...], ...]
    closed = true
    [[obstacles]]
    kind = "cylinder"   # "sphere" | "cylinder" | "box" | "halfspace"
    ...
    [limits]            # optional override [deg]
    lower = [...]
    upper = [...]
    velocity_deg_s = 90.0   # or one per joint [deg/s]; the URDF's <limit velocity> by default
    acceleration_deg_s2 = 360.0  # or one per joint [deg/s^2]; none by default
    [planner]           # optional, see PlannerSettings
    spacing_deg = 0.5
    [controller]        # optional, see ControllerSettings (eq. 8 executor)
    rate_hz = 150.0
    [failures]          # optional: how often each joint fails (best effort)
    rate = [1, 1, 2]    # one per joint, any unit (only the ratios count); equal by default

Every problem found while reading raises :class:`~ftp.exceptions.TaskFileError`
naming the file and the dotted field.
"""

from __future__ import annotations

import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple, TypeVar

import numpy as np

from .exceptions import InvalidSetting, TaskFileError
from .model.arm import Arm
from .model.collision import MAX_OBSTACLES
from .model.obstacles import OBSTACLE_KINDS, Obstacle
from .model.robot import Robot
from .model.task_robot import load_robot, task_arm
from .model.task_space import TASK_SPACE_KINDS, TASK_SPACES, TaskSpace
from .path import CartesianPath, CirclePath, PolylinePath
from .settings import ControllerSettings, PlannerSettings
from .tables import MAX_KEY_PARTS, SHOWN, TableReader, long_dotted_key, nesting_depth, shown

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = [
    "Limits",
    "Task",
    "RobotSpec",
    "load_task",
    "parse_task",
    "PLACEHOLDER_DURATION",
    "SHORTEST",
]

PATH_KINDS = ("polyline", "circle")
#: Longest task file [bytes]: read in full, so bounded.
MAX_FILE_BYTES = 64 << 20
#: Deepest nesting of tables and arrays in a task file (the format needs 3).
MAX_DEPTH = 8
#: ``[task] duration`` asking for the shortest duration the velocity and acceleration limits allow.
SHORTEST = "shortest"
#: The path's duration [s] of a ``duration = "shortest"`` task before it is set.
PLACEHOLDER_DURATION = 1.0
SettingsT = TypeVar("SettingsT", PlannerSettings, ControllerSettings)
ROBOT_SOURCES = ("urdf", "xacro", "model")


@dataclass(frozen=True)
class RobotSpec:
    """Where the robot comes from.

    Attributes:
        source: ``"urdf"``, ``"xacro"`` or ``"model"``.
        location: Absolute file path, or the example-robot-data name.
        tip: Tip frame name.
        trusted: ``[robot] trusted``: full xacro, no path or size checks.
        package_dirs: ``[robot] package_dirs``, absolute.
        srdf: ``[robot] srdf``, absolute, or ``None``.
        args: ``[robot] args``: values of a xacro file's ``<xacro:arg>``
            directives, as ``(name, text)`` pairs sorted by name.
    """

    source: str
    location: str
    tip: str
    trusted: bool = False
    package_dirs: tuple[str, ...] = ()
    srdf: str | None = None
    args: tuple[tuple[str, str], ...] = ()


@dataclass(frozen=True)
class Task:
    """A parsed, validated task (plain data: safe to send to another process).

    Attributes:
        name: Task name.
        file: The task file, or ``None``.
        robot: Robot source and tip frame.
        task_space: The task space and its parameters (``[task] space`` and
            the space's own keys).
        path: The Cartesian path.
        steps: Number of path samples ``P``.
        obstacles: Obstacles.
        lower: Joint-limit override [rad], or ``None``.
        upper: Joint-limit override [rad], or ``None``.
        velocity_limit: ``[limits] velocity_deg_s`` [rad/s], one per joint
            or one for all (checked against the robot when it is built), or
            ``None``: the URDF's ``<limit velocity>``.
        acceleration_limit: ``[limits] acceleration_deg_s2`` [rad/s^2], one
            per joint or one for all (checked against the robot when it is
            built), or ``None``: no limit (a URDF gives none).
        duration_shortest: ``[task] duration = "shortest"``: the path's
            duration is a placeholder (:data:`PLACEHOLDER_DURATION`) until the
            pipeline plans once and sets the shortest duration the velocity
            and acceleration limits allow for the trajectory found
            (:func:`ftp.execution.velocity.shortest_duration`).
        clearance: Margin between links and obstacles [m].
        settings: Planner settings.
        controller: Settings of the eq. (8) executor.
        failure_rates: ``[failures] rate``, one per joint in model order
            (checked against the robot when the problem is built), or
            ``None``: every joint equally likely to fail.
        start: ``[task] start``: the arm's posture at the path's start (n,)
            [rad], one angle per joint in model order (checked against the
            robot when the problem is built, :mod:`ftp.planner.start`), or
            ``None``: any posture on the path's first point.
        document: The table the task was parsed from (plain data), used to
            save a self-contained copy next to the results.
    """

    name: str
    file: str | None
    robot: RobotSpec
    task_space: TaskSpace
    path: CartesianPath
    steps: int
    obstacles: tuple[Obstacle, ...] = ()
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None
    velocity_limit: np.ndarray | None = None
    acceleration_limit: np.ndarray | None = None
    duration_shortest: bool = False
    clearance: float = 0.0
    settings: PlannerSettings = field(default_factory=PlannerSettings)
    controller: ControllerSettings = field(default_factory=ControllerSettings)
    failure_rates: tuple[float, ...] | None = None
    start: np.ndarray | None = None
    document: dict[str, Any] | None = field(default=None, compare=False, repr=False)

    @property
    def space(self) -> str:
        """Task space name, one of :data:`~ftp.model.task_space.TASK_SPACES`."""
        return self.task_space.name

    @property
    def rotation_tool_world(self) -> np.ndarray | None:
        """Tool orientation (3, 3) of a ``"pose"`` task, else ``None``."""
        rotation = getattr(self.task_space, "rotation_tool_world", None)
        return None if rotation is None else np.asarray(rotation)

    @property
    def duration(self) -> float:
        """Path duration [s]."""
        return self.path.duration

    def times(self) -> np.ndarray:
        """Planner instants ``t_k`` [s]."""
        return self.path.times(self.steps)

    def build_arm(self, urdf_text: str | None = None) -> Arm:
        """Build the task's arm from its ``[robot]`` table (no task space, limits or obstacles).

        Args:
            urdf_text: The robot file as URDF text
                (:func:`ftp.model.task_robot.robot_text`), loaded instead of
                reading the file (a worker on another machine); ``None``
                reads it.

        Raises:
            TaskFileError: If the arm cannot be built (wraps the cause).
        """
        return task_arm(self.robot, self.file, urdf_text)

    def build_robot(self, urdf_text: str | None = None, arm: Arm | None = None) -> Robot:
        """The task's arm in the task's world: its task space, limits and obstacles.

        Args:
            urdf_text: The robot file as URDF text (:meth:`build_arm`);
                ignored when ``arm`` is given.
            arm: The task's arm, already built (:meth:`build_arm`, say once
                for many tasks on one arm); built here when ``None``.

        Raises:
            TaskFileError: If the robot cannot be loaded (wraps the cause).
        """
        return load_robot(
            self.robot,
            self.file,
            urdf_text,
            arm,
            space=self.task_space,
            lower=self.lower,
            upper=self.upper,
            velocity_limit=self.velocity_limit,
            acceleration_limit=self.acceleration_limit,
            obstacles=self.obstacles,
            clearance=self.clearance,
        )


# -- parsing helpers ----------------------------------------------------------


def _file_name(path: Path) -> str:
    """A file name for a message: as is, or its cut repr when long or not printable."""
    text = str(path)
    return text if len(text) <= 2 * SHOWN and text.isprintable() else shown(text)


def _parse_robot(r: TableReader, base: Path) -> RobotSpec:
    sources = [s for s in ROBOT_SOURCES if r.has(s)]
    if len(sources) != 1:
        raise r.error(
            "urdf",
            "give exactly one robot source" if sources else "missing robot source",
            ROBOT_SOURCES,
        )
    source = sources[0]
    location = r.string(source)
    if source != "model":
        path = (base / location).resolve()
        if not path.is_file():
            raise r.error(source, f"file not found: {path}")
        location = str(path)
    r.reject_unknown({*ROBOT_SOURCES, "tip", "trusted", "package_dirs", "srdf", "args"})
    dirs = r.get("package_dirs", [])
    if not isinstance(dirs, list) or not all(isinstance(d, str) for d in dirs):
        raise r.error("package_dirs", f"must be an array of strings, got {dirs!r}")
    package_dirs = []
    for d in dirs:
        path = (base / d).resolve()
        if not path.is_dir():
            raise r.error("package_dirs", f"directory not found: {path}")
        package_dirs.append(str(path))
    trusted = r.boolean("trusted", False)
    srdf = None
    if r.has("srdf"):
        srdf_path = (base / r.string("srdf")).resolve()
        if not srdf_path.is_file():
            raise r.error("srdf", f"file not found: {srdf_path}")
        srdf = str(srdf_path)
    args = _parse_xacro_args(r, source, location)
    return RobotSpec(source, location, r.string("tip"), trusted, tuple(package_dirs), srdf, args)


#: A xacro argument's name.
_ARG_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
#: A ``<xacro:arg name="...">`` declaration.
_ARG_DECLARATION = re.compile(r"<xacro:arg\s+name\s*=\s*[\"']([^\"']+)[\"']")


def _parse_xacro_args(r: TableReader, source: str, location: str) -> tuple[tuple[str, str], ...]:
    """``[robot] args``: names the xacro file declares, each a string, number or boolean."""
    if not r.has("args"):
        return ()
    if source != "xacro":
        raise r.error("args", f"only applies to a xacro robot file, not to {source} = ...")
    table = r.subtable("args")
    try:
        with open(location, "rb") as stream:  # the file is checked when the robot is built
            text = stream.read(MAX_FILE_BYTES).decode("utf-8", errors="replace")
    except OSError:
        text = ""
    declared = sorted(set(_ARG_DECLARATION.findall(text)))
    out = []
    for name, value in sorted(table.table.items()):
        if not _ARG_NAME.fullmatch(name) or name not in declared:
            raise table.error(name, "not an argument of the xacro file", declared)
        if isinstance(value, bool):
            out.append((name, str(value).lower()))
        elif isinstance(value, (int, float)):
            out.append((name, repr(table.number(name))))
        else:
            out.append((name, table.string(name)))
    return tuple(out)


def _parse_path(p: TableReader, dim: int, duration: float) -> CartesianPath:
    kind = p.string("kind", choices=PATH_KINDS)
    if kind == "polyline":
        p.reject_unknown({"kind", "points", "closed"})
        points = p.array("points", (None, dim))
        if len(points) < 2:
            raise p.error("points", "needs at least two points")
        closed = p.boolean("closed", False)
        path: CartesianPath = PolylinePath(points, duration, closed)
        if path.length <= 0:
            raise p.error("points", "the path has zero length")
        return path
    p.reject_unknown({"kind", "center", "radius", "normal", "start", "turns"})
    center = p.array("center", (dim,))
    radius = p.number("radius", positive=True)
    normal = p.array("normal", (3,), [0.0, 0.0, 1.0])
    if np.linalg.norm(normal) < 1e-12:
        raise p.error("normal", "must be a non-zero vector")
    default_start = center + np.eye(dim)[0] * radius
    start = p.array("start", (dim,), default_start.tolist())
    rel = np.zeros(3)
    rel[:dim] = start - center
    rel = rel - (rel @ normal) * normal / (normal @ normal)
    if np.linalg.norm(rel) < 1e-9:
        raise p.error("start", "must not lie on the circle's axis")
    turns = p.number("turns", 1.0, positive=True)
    return CirclePath(center, radius, normal, start, duration, turns)


def _parse_obstacle(o: TableReader, index: int) -> Obstacle:
    kind = o.string("kind", choices=list(OBSTACLE_KINDS))
    return OBSTACLE_KINDS[kind].from_table(o, f"{kind}_{index}")


def _parse_settings(s: TableReader, kind: type[SettingsT]) -> SettingsT:
    """Settings from a table; the settings class validates its own values."""
    s.reject_unknown(set(kind.names()))
    values = {name: s.get(name) for name in kind.names() if s.has(name)}
    try:
        return kind(**values)
    except InvalidSetting as exc:
        raise s.error(exc.name, f"{exc.reason}, got {exc.value!r}") from None


def _parse_failures(f: TableReader) -> tuple[float, ...] | None:
    """``[failures] rate``: non-negative, not all zero (the count is checked on the robot)."""
    f.reject_unknown({"rate"})
    if not f.has("rate"):
        return None
    rates = f.array("rate", (None,))
    if len(rates) == 0 or np.any(rates < 0) or not rates.sum() > 0:
        raise f.error("rate", "must be non-negative numbers, one per joint, not all zero")
    return tuple(float(r) for r in rates)


def _parse_start(t: TableReader) -> np.ndarray | None:
    """``[task] start``: the arm's posture at t = 0 [deg] -> [rad], or ``None``.

    One angle per joint (the count is checked on the robot); a named posture
    (an SRDF's ``group_state``) is not read.
    """
    if not t.has("start"):
        return None
    if isinstance(t.get("start"), str):
        raise t.error(
            "start",
            "must be an array of angles [deg], one per joint (named postures are not supported)",
        )
    start = t.array("start", (None,))
    if len(start) == 0:
        raise t.error("start", "must be an array of angles [deg], one per joint, got []")
    return np.deg2rad(start)


def _parse_task_space(t: TableReader) -> TaskSpace:
    """The ``[task]`` table's task space, its keys checked against the space's own."""
    space_keys = {key for kind in TASK_SPACE_KINDS.values() for key in kind.keys}
    t.reject_unknown({"space", "duration", "steps", "clearance", "start", *space_keys})
    space_kind = TASK_SPACE_KINDS[t.string("space", choices=TASK_SPACES)]
    for key in sorted(space_keys - set(space_kind.keys)):
        if t.has(key):
            owners = [n for n, kind in TASK_SPACE_KINDS.items() if key in kind.keys]
            where = " or ".join(f'space = "{n}"' for n in owners)
            raise t.error(key, f"only applies to {where}, not to space = {space_kind.name!r}")
    return space_kind.from_table(t)


def _parse_obstacles(top: TableReader) -> tuple[Obstacle, ...]:
    """The ``[[obstacles]]`` array of tables, at most :data:`MAX_OBSTACLES`."""
    raw_obstacles = top.get("obstacles", [])
    if not isinstance(raw_obstacles, list):
        raise top.error("obstacles", "must be an array of tables ([[obstacles]])")
    if len(raw_obstacles) > MAX_OBSTACLES:
        raise top.error(
            "obstacles", f"{len(raw_obstacles)} obstacles: at most {MAX_OBSTACLES} are supported"
        )
    obstacles = []
    for i, item in enumerate(raw_obstacles):
        if not isinstance(item, dict):
            raise top.error(f"obstacles[{i}]", "must be a table")
        obstacles.append(_parse_obstacle(TableReader(top.file, item, f"obstacles[{i}]"), i))
    return tuple(obstacles)


class Limits(NamedTuple):
    """The ``[limits]`` overrides, ``None`` where the robot file's hold.

    Attributes:
        lower: Lower joint limits [rad].
        upper: Upper joint limits [rad].
        velocity: Joint velocity limits [rad/s], (1,) for all joints or (n,).
        acceleration: Joint acceleration limits [rad/s^2], (1,) for all
            joints or (n,).
    """

    lower: np.ndarray | None
    upper: np.ndarray | None
    velocity: np.ndarray | None
    acceleration: np.ndarray | None = None


def _parse_rate_limit(lim: TableReader, key: str, unit: str) -> np.ndarray | None:
    """A ``[limits]`` rate limit [unit] -> [rad/...]: one positive number, or one per joint."""
    if not lim.has(key):
        return None
    if isinstance(lim.get(key), list):
        values = lim.array(key, (None,))
    else:
        values = np.array([lim.number(key, positive=True)])
    if len(values) == 0 or np.any(values <= 0):
        raise lim.error(
            key, f"must be positive numbers [{unit}]: one for all joints or one per joint"
        )
    return np.asarray(np.deg2rad(values))


def _parse_limits(top: TableReader) -> Limits:
    """The ``[limits]`` overrides: ``lower`` and ``upper`` [deg], the rate limits.

    ``velocity_deg_s`` [deg/s] and ``acceleration_deg_s2`` [deg/s^2], each
    one number for all joints or one per joint (the count is checked on the robot).
    """
    if not top.has("limits"):
        return Limits(None, None, None, None)
    lim = top.subtable("limits")
    lim.reject_unknown({"lower", "upper", "velocity_deg_s", "acceleration_deg_s2"})
    velocity = _parse_rate_limit(lim, "velocity_deg_s", "deg/s")
    acceleration = _parse_rate_limit(lim, "acceleration_deg_s2", "deg/s^2")
    if not (lim.has("lower") or lim.has("upper")):
        return Limits(None, None, velocity, acceleration)
    lower = np.deg2rad(lim.array("lower", (None,)))
    upper = np.deg2rad(lim.array("upper", (None,)))
    if lower.shape != upper.shape:
        raise lim.error("upper", f"must have as many entries as lower ({len(lower)})")
    if np.any(lower >= upper):
        raise lim.error("upper", "every upper limit must exceed its lower limit")
    return Limits(lower, upper, velocity, acceleration)


def _parse_duration(t: TableReader) -> tuple[float, bool]:
    """``[task] duration`` [s]: a positive number, or ``"shortest"`` (a placeholder and True)."""
    if isinstance(t.get("duration"), str):
        t.string("duration", choices=(SHORTEST,))
        return PLACEHOLDER_DURATION, True
    return t.number("duration", positive=True), False


def parse_task(data: dict[str, Any], file: str | None = None, base: Path | None = None) -> Task:
    """Validate a task given as a dictionary (the parsed TOML).

    Args:
        data: The task table.
        file: Name of the file it came from, for messages.
        base: Directory that relative paths are resolved against.

    Raises:
        TaskFileError: Naming the file and the dotted field of the problem.
    """
    base = base or Path.cwd()
    top = TableReader(file, data, "")
    top.reject_unknown(
        {
            "name",
            "robot",
            "task",
            "path",
            "obstacles",
            "limits",
            "planner",
            "controller",
            "failures",
        }
    )
    name = top.string("name", Path(file).stem if file else "task")
    try:  # the robot file's name is checked on disk: the one file access of parsing
        robot = _parse_robot(top.subtable("robot"), base)
    except (OSError, ValueError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise TaskFileError(file, "robot", f"the robot file cannot be read: {reason}") from None
    t = top.subtable("task")
    task_space = _parse_task_space(t)
    duration, shortest = _parse_duration(t)
    steps = t.integer("steps", 200, minimum=3)
    clearance = t.number("clearance", 0.0)
    if clearance < 0:
        raise t.error("clearance", "must not be negative")
    path = _parse_path(top.subtable("path"), task_space.position_dim, duration)
    obstacles = _parse_obstacles(top)
    limits = _parse_limits(top)
    settings = _parse_settings(top.subtable("planner", required=False), PlannerSettings)
    controller = _parse_settings(top.subtable("controller", required=False), ControllerSettings)
    failure_rates = _parse_failures(top.subtable("failures", required=False))
    start = _parse_start(t)
    task = Task(
        name=name,
        file=file,
        robot=robot,
        task_space=task_space,
        path=path,
        steps=steps,
        obstacles=obstacles,
        lower=limits.lower,
        upper=limits.upper,
        velocity_limit=limits.velocity,
        acceleration_limit=limits.acceleration,
        duration_shortest=shortest,
        clearance=clearance,
        settings=settings,
        controller=controller,
        failure_rates=failure_rates,
        start=start,
        document=data,
    )
    return task


def load_task(path: str | Path) -> Task:
    """Read and validate a task file.

    Args:
        path: The TOML task file.

    Returns:
        The validated :class:`Task`: plain data, nothing is loaded. The robot
        file is read when the robot is built (:meth:`Task.build_robot`, or
        :meth:`ftp.PlanningProblem.from_task`), which checks the tip frame,
        the limits' length and the redundancy.

    Raises:
        TaskFileError: If the file is missing, is not TOML, or any field is
            wrong; the message names the file and the field.
    """
    path = Path(path)
    name = _file_name(path)
    try:
        if not path.is_file():
            what = "a directory, not a task file" if path.is_dir() else "task file not found"
            raise TaskFileError(name, "file", what)
        with path.open("rb") as stream:
            raw = stream.read(MAX_FILE_BYTES + 1)
        if len(raw) > MAX_FILE_BYTES:
            raise TaskFileError(name, "file", f"larger than {MAX_FILE_BYTES >> 20} MiB")
        text = raw.decode("utf-8")
        if long_dotted_key(text):  # the TOML parser's time is quadratic in its parts
            raise TaskFileError(name, "file", f"a dotted key of more than {MAX_KEY_PARTS} parts")
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise TaskFileError(name, "file", f"not valid TOML: {exc}") from None
    except UnicodeDecodeError as exc:
        reason = f"not UTF-8 text: {exc.reason} at byte {exc.start}"
        raise TaskFileError(name, "file", reason) from None
    except RecursionError:
        raise TaskFileError(name, "file", "nested too deeply to be a task file") from None
    except (OSError, ValueError) as exc:  # a NUL byte, a name too long, no permission
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise TaskFileError(name, "file", f"cannot be read: {reason}") from None
    if nesting_depth(data, MAX_DEPTH) > MAX_DEPTH:
        raise TaskFileError(name, "file", f"nested more than {MAX_DEPTH} deep")
    return parse_task(data, str(path), path.parent)
