"""Task spaces: which part of the tip pose the Cartesian path prescribes.

A task space maps the tip pose to task coordinates of dimension ``m`` and the
6-row world-aligned tip Jacobian to the ``m``-row task Jacobian. One frozen
dataclass per kind, registered by its task-file name in
:data:`TASK_SPACE_KINDS`; each owns its dimension, its task-file keys under
``[task]``, its error and its Jacobian:

- :class:`PlanarPosition` (``"xy"``): :math:`x = (p_x, p_y)`, ``m = 2``;
- :class:`Position` (``"xyz"``): :math:`x = p`, ``m = 3``;
- :class:`ToolAxis` (``"axis"``): the position and the direction of one tool
  axis, the rotation about it free (drilling, gluing, welding, spraying,
  milling), ``m = 5``;
- :class:`Pose` (``"pose"``): position and a fixed tool orientation
  :math:`R_d`, ``m = 6``; the orientation error is
  :math:`\\phi = \\log(R_d R^T)` (world frame).

Errors are :math:`e = x_d - x(\\theta)`: position [m], then orientation
[rad]; the task Jacobian :math:`J` is (at least on the preimage) the
derivative of :math:`-e`, so that the Newton step :math:`J^+ e` drives
:math:`e` to zero.

For the positions :math:`J` is the linear rows of the world-aligned tip
Jacobian, exactly. For the pose's orientation rows the exact derivative is
:math:`J_r^{-1}(\\phi)\\, J_{ang}` (:math:`J_r^{-1}` the inverse right
Jacobian of SO(3)); ftp uses :math:`J_{ang}`: the two agree exactly where the
orientation error vanishes, that is on the preimage, where the planner
evaluates it, and to first order in :math:`|\\phi|` elsewhere, which is enough
for the damped Newton and resolution steps that drive :math:`\\phi` to zero
(``tests/test_kinematics.py`` checks both statements by finite differences).

The axis error: with :math:`a = R\\, t` the tool axis :math:`t` (tip frame,
unit) in the world and :math:`d` the desired direction (world, unit), and
:math:`(u, v, d)` a right-handed orthonormal basis chosen once,
:math:`\\phi = \\vartheta\\, (a \\times d) / |a \\times d|` is the smallest
rotation taking :math:`a` onto :math:`d` (:math:`\\vartheta = \\angle(a, d)`)
and the orientation error is its components :math:`(u \\cdot \\phi,
v \\cdot \\phi)`. Its norm is the angle between the axis and the direction:
zero exactly when :math:`a = d`, :math:`\\pi` when the axis points the other
way (where the direction of :math:`\\phi` is undefined: ftp takes
:math:`(\\pi, 0)` there, with zero Jacobian rows). Its Jacobian is the exact
derivative of :math:`-e` everywhere else (``tests/test_task_space.py``
checks it by finite differences on random postures); on the preimage it is
:math:`(u^T J_{ang}, v^T J_{ang})`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from scipy.spatial.transform import Rotation

from .. import kernels
from ..exceptions import FtpError
from ..tables import TableReader

__all__ = [
    "TaskSpace",
    "PlanarPosition",
    "Position",
    "ToolAxis",
    "Pose",
    "TASK_SPACE_KINDS",
    "TASK_SPACES",
    "make_task_space",
    "plannable_spaces",
    "redundancy_hint",
]

#: Below this :math:`|a \times d|` the axis error uses its series (no 0/0).
_SERIES_BELOW = 1e-4


@dataclass(frozen=True, eq=False)
class TaskSpace:
    """A task space (base of the kinds).

    Attributes:
        name: The kind's task-file name (class attribute).
        dim: Task dimension ``m`` (class attribute).
        position_dim: Number of task coordinates that are positions [m]
            (class attribute); the path has this dimension.
        needs_rotation: Whether the error or the Jacobian use the tip
            orientation and the angular Jacobian rows (class attribute).
        keys: The kind's task-file keys under ``[task]`` (class attribute).
        kernel_kind: How the compiled alternate-trajectory kernel evaluates
            this space (:data:`ftp.kernels.KIND_POSITION`,
            :data:`~ftp.kernels.KIND_POSE`), or ``None`` when it does not
            (the planner then runs the numpy path; the default, so that a new
            kind is never evaluated as another) (class attribute).
    """

    name: ClassVar[str]
    dim: ClassVar[int]
    position_dim: ClassVar[int] = 3
    needs_rotation: ClassVar[bool] = False
    keys: ClassVar[tuple[str, ...]] = ()
    kernel_kind: ClassVar[int | None] = None

    @property
    def kernel_rotation(self) -> np.ndarray:
        """The space's parameters as the kernel reads them (identity here).

        A pose's :math:`R_d`, the axis's vectors; the identity for positions.
        """
        return np.eye(3)

    @classmethod
    def from_table(cls, table: TableReader) -> TaskSpace:
        """Read the kind's keys from the ``[task]`` table (none by default).

        Raises:
            TaskFileError: Through ``table``, naming the field.
        """
        del table
        return cls()

    def describe(self) -> str:
        """The space and its parameters, for ``ftp info``."""
        return f"{self.name}  (m = {self.dim})"

    def error(
        self,
        tip_rotation_world: np.ndarray,
        tip_position_world: np.ndarray,
        target: np.ndarray,
    ) -> np.ndarray:
        """Task-space error :math:`e = x_d - x(\\theta)` for a batch.

        Args:
            tip_rotation_world: Tip orientations, (N, 3, 3) (only read when
                :attr:`needs_rotation`).
            tip_position_world: Tip positions [m], (N, 3).
            target: Target task coordinates (position part), shape
                ``(position_dim,)`` or ``(N, position_dim)``.

        Returns:
            Errors, shape (N, m): position [m], then orientation [rad].
        """
        position_error = target - tip_position_world[:, : self.position_dim]
        if self.dim == self.position_dim:
            return position_error
        return np.concatenate([position_error, self._orientation_error(tip_rotation_world)], axis=1)

    def jacobian(
        self, jacobian_world: np.ndarray, tip_rotation_world: np.ndarray | None = None
    ) -> np.ndarray:
        """Task Jacobian (N, m, n) from the world-aligned 6-row Jacobian (N, 6, n).

        Args:
            jacobian_world: Tip Jacobians, rows 0-2 linear, 3-5 angular.
            tip_rotation_world: Tip orientations (N, 3, 3); needed when
                :attr:`needs_rotation`.
        """
        linear = jacobian_world[:, : self.position_dim, :]
        if self.dim == self.position_dim:
            return linear
        rows = self._orientation_jacobian(jacobian_world[:, 3:, :], tip_rotation_world)
        return np.concatenate([linear, rows], axis=1)

    def _orientation_error(self, tip_rotation_world: np.ndarray) -> np.ndarray:
        """Orientation part of :math:`e` (N, m - position_dim) [rad]."""
        raise NotImplementedError  # pragma: no cover - only the orientation kinds

    def _orientation_jacobian(
        self, angular: np.ndarray, tip_rotation_world: np.ndarray | None
    ) -> np.ndarray:
        """Orientation rows of the task Jacobian from the angular rows (N, 3, n)."""
        raise NotImplementedError  # pragma: no cover - only the orientation kinds


@dataclass(frozen=True, eq=False)
class PlanarPosition(TaskSpace):
    """Planar position :math:`(p_x, p_y)` of the tip, ``m = 2``."""

    name: ClassVar[str] = "xy"
    dim: ClassVar[int] = 2
    position_dim: ClassVar[int] = 2
    kernel_kind: ClassVar[int | None] = kernels.KIND_POSITION


@dataclass(frozen=True, eq=False)
class Position(TaskSpace):
    """Position :math:`p` of the tip, ``m = 3``."""

    name: ClassVar[str] = "xyz"
    dim: ClassVar[int] = 3
    kernel_kind: ClassVar[int | None] = kernels.KIND_POSITION


def _unit_vector(value: Any, label: str) -> np.ndarray:
    """``value`` as a unit 3-vector (a new read-only array).

    Raises:
        FtpError: If it is not three finite numbers or is (nearly) zero.
    """
    vector = np.array(value, dtype=float).reshape(-1)
    if vector.shape != (3,) or not np.all(np.isfinite(vector)):
        raise FtpError(f"{label} must be three finite numbers, got {value!r}")
    norm = float(np.linalg.norm(vector))
    if not norm > 1e-12:
        raise FtpError(f"{label} must be a non-zero vector, got {value!r}")
    vector = vector / norm
    vector.flags.writeable = False
    return vector


def _unit_key(table: TableReader, key: str, default: list[float]) -> np.ndarray:
    """A non-zero 3-vector key of ``[task]``, normalised."""
    vector = table.array(key, (3,), default)
    if not np.linalg.norm(vector) > 1e-12:
        raise table.error(key, f"must be a non-zero vector, got {vector.tolist()}")
    return vector / np.linalg.norm(vector)


@dataclass(frozen=True, eq=False)
class ToolAxis(TaskSpace):
    """Position and the direction of one tool axis, ``m = 5``.

    The rotation about the axis is free: a 6-joint arm has ``r = 1`` and a
    7-joint arm ``r = 2``. See the module docstring for the error.

    Attributes:
        tool_axis: The tool axis in the tip frame, unit (normalised on
            construction; task-file key ``tool_axis``, default z).
        direction: The direction it must point to in the world, unit
            (``direction``, default -z: the tool points down).
        basis: The unit vectors :math:`(u, v)` (2, 3) of the orientation
            error, orthogonal to ``direction``, :math:`u \\times v = d`.
    """

    name: ClassVar[str] = "axis"
    dim: ClassVar[int] = 5
    needs_rotation: ClassVar[bool] = True
    keys: ClassVar[tuple[str, ...]] = ("tool_axis", "direction")
    kernel_kind: ClassVar[int | None] = kernels.KIND_AXIS
    tool_axis: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    direction: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, -1.0]))
    basis: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        """Normalise the vectors and choose the basis of the error."""
        tool_axis = _unit_vector(self.tool_axis, "tool_axis")
        d = _unit_vector(self.direction, "direction")
        helper = np.array([1.0, 0.0, 0.0]) if abs(d[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        u = np.cross(helper, d)
        u /= np.linalg.norm(u)
        basis = np.array([u, np.cross(d, u)])
        basis.flags.writeable = False
        object.__setattr__(self, "tool_axis", tool_axis)
        object.__setattr__(self, "direction", d)
        object.__setattr__(self, "basis", basis)

    @classmethod
    def from_table(cls, table: TableReader) -> ToolAxis:
        """``tool_axis`` (tip frame) and ``direction`` (world), both non-zero."""
        return cls(
            tool_axis=_unit_key(table, "tool_axis", [0.0, 0.0, 1.0]),
            direction=_unit_key(table, "direction", [0.0, 0.0, -1.0]),
        )

    def describe(self) -> str:
        """Space, dimension, tool axis and direction."""

        def shown(vector: np.ndarray) -> str:
            return "[" + ", ".join(f"{x:.4g}" for x in vector) + "]"

        return (
            f"{self.name}  (m = {self.dim}): tool axis {shown(self.tool_axis)} (tip frame) "
            f"along {shown(self.direction)} (world)"
        )

    @property
    def kernel_rotation(self) -> np.ndarray:
        """The kernel's parameters (4, 3): the tool axis, then u, v and the direction."""
        return np.ascontiguousarray(
            np.vstack([self.tool_axis, self.basis, self.direction]), dtype=np.float64
        )

    def world_axis(self, tip_rotation_world: np.ndarray) -> np.ndarray:
        """The tool axis in the world :math:`a = R t` (N, 3)."""
        return np.einsum("nij,j->ni", tip_rotation_world, self.tool_axis)

    def _parts(self, axis_world: np.ndarray) -> tuple[np.ndarray, ...]:
        """:math:`w = (a \\cdot v, -a \\cdot u)`, :math:`s = |w|`, :math:`c = a \\cdot d`, flips.

        ``w`` is the :math:`(u, v)` components of :math:`a \\times d`.
        """
        along_u = axis_world @ self.basis[0]
        along_v = axis_world @ self.basis[1]
        w = np.stack([along_v, -along_u], axis=1)  # (u, v) components of a x d
        s = np.hypot(along_u, along_v)  # |a x d| = sin(angle)
        c = axis_world @ self.direction  # cos(angle)
        flipped = (s < 1e-300) & (c <= 0)  # pointing the other way: phi undefined
        return w, s, c, flipped

    def _orientation_error(self, tip_rotation_world: np.ndarray) -> np.ndarray:
        w, s, c, flipped = self._parts(self.world_axis(tip_rotation_world))
        gain = _angle_over_sine(s, c)
        error = gain[:, None] * w
        error[flipped] = (np.pi, 0.0)
        return error

    def _orientation_jacobian(
        self, angular: np.ndarray, tip_rotation_world: np.ndarray | None
    ) -> np.ndarray:
        if tip_rotation_world is None:
            raise FtpError("the axis task Jacobian needs the tip orientation")
        a = self.world_axis(tip_rotation_world)
        w, s, c, flipped = self._parts(a)
        # a' = omega_j x a for each joint column j: (N, 3, n)
        a_dot = np.cross(angular, a[:, :, None], axisa=1, axisb=1, axisc=1)
        u, v = self.basis
        w_dot = np.stack(
            [np.einsum("i,nij->nj", v, a_dot), -np.einsum("i,nij->nj", u, a_dot)], axis=1
        )
        c_dot = np.einsum("i,nij->nj", self.direction, a_dot)
        gain = _angle_over_sine(s, c)
        curvature = _gain_slope(s, c)
        radius2 = s * s + c * c
        w_w_dot = np.einsum("ni,nij->nj", w, w_dot)
        error_dot = (
            gain[:, None, None] * w_dot
            + w[:, :, None] * (curvature[:, None] * w_w_dot - c_dot / radius2[:, None])[:, None, :]
        )
        rows = -error_dot  # the task Jacobian is the derivative of -e
        rows[flipped] = 0.0
        return rows


def _angle_over_sine(s: np.ndarray, c: np.ndarray) -> np.ndarray:
    """:math:`g = \\operatorname{atan2}(s, c) / s`, by its series near :math:`s = 0, c > 0`."""
    series = (s < _SERIES_BELOW) & (c > 0)
    s_safe = np.where(series, 1.0, np.maximum(s, 1e-300))
    c_safe = np.where(series, c, 1.0)
    q = (s / c_safe) ** 2
    near = (1.0 - q / 3.0 + q * q / 5.0) / c_safe
    return np.where(series, near, np.arctan2(s, c) / s_safe)


def _gain_slope(s: np.ndarray, c: np.ndarray) -> np.ndarray:
    """:math:`(\\partial g / \\partial s) / s = (c s / (s^2 + c^2) - \\vartheta) / s^3`.

    By its series :math:`-2/(3c^3) + 4 s^2 / (5 c^5)` near :math:`s = 0, c > 0`.
    """
    series = (s < _SERIES_BELOW) & (c > 0)
    s_safe = np.where(series, 1.0, np.maximum(s, 1e-100))
    c_safe = np.where(series, c, 1.0)
    near = -2.0 / (3.0 * c_safe**3) + 0.8 * s * s / c_safe**5
    far = (c * s_safe / (s_safe * s_safe + c * c) - np.arctan2(s_safe, c)) / s_safe**3
    return np.where(series, near, far)


@dataclass(frozen=True, eq=False)
class Pose(TaskSpace):
    """Position and a fixed tool orientation, ``m = 6``.

    Attributes:
        rotation_tool_world: Desired tip orientation (3, 3) (task-file key
            ``rpy_deg``: roll, pitch, yaw about fixed x, y, z [deg]).
    """

    name: ClassVar[str] = "pose"
    dim: ClassVar[int] = 6
    needs_rotation: ClassVar[bool] = True
    keys: ClassVar[tuple[str, ...]] = ("rpy_deg",)
    kernel_kind: ClassVar[int | None] = kernels.KIND_POSE
    rotation_tool_world: np.ndarray = field(default_factory=lambda: np.eye(3))

    @property
    def kernel_rotation(self) -> np.ndarray:
        """The goal orientation :math:`R_d`."""
        return np.ascontiguousarray(self.rotation_tool_world, dtype=np.float64)

    @classmethod
    def from_table(cls, table: TableReader) -> Pose:
        """``rpy_deg`` (default ``[0, 0, 0]``)."""
        rpy = table.array("rpy_deg", (3,), [0.0, 0.0, 0.0])
        return cls(Rotation.from_euler("xyz", rpy, degrees=True).as_matrix())

    def _orientation_error(self, tip_rotation_world: np.ndarray) -> np.ndarray:
        rel = np.ascontiguousarray(
            self.rotation_tool_world @ np.transpose(tip_rotation_world, (0, 2, 1))
        )
        rotvec = np.empty((len(rel), 3))
        kernels.run_rows(kernels.rotvec_kernel, len(rel), rel, rotvec)
        return rotvec

    def _orientation_jacobian(
        self, angular: np.ndarray, tip_rotation_world: np.ndarray | None
    ) -> np.ndarray:
        return angular


#: The task spaces by task-file name, in order of dimension.
TASK_SPACE_KINDS: dict[str, type[TaskSpace]] = {
    kind.name: kind for kind in (PlanarPosition, Position, ToolAxis, Pose)
}
#: Their names, the valid values of ``[task] space``.
TASK_SPACES = tuple(TASK_SPACE_KINDS)


def make_task_space(name: str, rotation_tool_world: np.ndarray | None = None) -> TaskSpace:
    """The task space called ``name`` with its default parameters.

    Args:
        name: One of :data:`TASK_SPACES`.
        rotation_tool_world: The tool orientation of a ``"pose"`` space
            (identity when ``None``; ignored by the other kinds).

    Raises:
        FtpError: If the name is unknown (naming the valid ones).
    """
    kind = TASK_SPACE_KINDS.get(name)
    if kind is None:
        raise FtpError(f"unknown task space {name!r} (valid: {', '.join(TASK_SPACES)})")
    if kind is Pose and rotation_tool_world is not None:
        return Pose(np.asarray(rotation_tool_world, dtype=float))
    return kind()


def plannable_spaces(joints: int, exact: bool = False) -> list[tuple[str, int]]:
    """The task spaces that give an arm of ``joints`` joints a redundancy it can be planned at.

    Args:
        joints: The arm's joint count n.
        exact: Only those of the exact method (r = 1 or 2); else every r >= 1
            (the sampled method plans any).

    Returns:
        ``(name, r)`` pairs, in order of dimension.
    """
    return [
        (name, joints - kind.dim)
        for name, kind in TASK_SPACE_KINDS.items()
        if joints - kind.dim >= 1 and (not exact or joints - kind.dim <= 2)
    ]


def redundancy_hint(joints: int, exact: bool = False) -> str:
    """Which task spaces an arm of ``joints`` joints can be planned in, for messages."""
    spaces = plannable_spaces(joints, exact)
    which = "r = 1 or 2" if exact else "r >= 1"
    if not spaces:
        return f"no task space gives {which} for n = {joints}"
    listed = ", ".join(f"{name} (r = {r})" for name, r in spaces)
    return f"spaces that give {which} for n = {joints}: {listed}"
