"""URDF from a Denavit-Hartenberg table.

Standard (distal) convention, row i = (d_i, a_i, alpha_i, theta_i offset):

.. math::

    {}^{i-1}T_i = R_z(\\theta_i)\\, T_z(d_i)\\, T_x(a_i)\\, R_x(\\alpha_i).

Modified (proximal, Craig) convention, row i = (d_i, a_{i-1}, alpha_{i-1},
theta_i offset):

.. math::

    {}^{i-1}T_i = R_x(\\alpha_{i-1})\\, T_x(a_{i-1})\\, R_z(\\theta_i)\\, T_z(d_i).

Either way the product splits into joint rotations :math:`R_z(q_i)` and
fixed transforms between them, which become the URDF joints' origins. Each
fixed transform's translation is drawn as two capsules (along the old x or
z axis, then along the new one) so that the arm has collision geometry.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from ..exceptions import RobotError, ShapeError
from .obstacles import rotation_z_to

__all__ = ["DH_CONVENTIONS", "DHRow", "dh_transforms", "from_dh"]

DH_CONVENTIONS = ("standard", "modified")


@dataclass(frozen=True)
class DHRow:
    """One row of a DH table.

    Attributes:
        d: Link offset along z [m].
        a: Link length along x [m] (:math:`a_{i-1}` in the modified convention).
        alpha: Twist about x [rad] (:math:`\\alpha_{i-1}` when modified).
        theta: Joint angle offset [rad]: joint angle = q + theta.
    """

    d: float
    a: float
    alpha: float
    theta: float = 0.0

    @classmethod
    def parse(cls, row: Any, index: int) -> DHRow:
        """A row from a mapping (keys d, a, alpha, theta) or a 3- or 4-sequence.

        Raises:
            RobotError: If a key is unknown or missing.
            ShapeError: If a sequence does not have 3 or 4 numbers.
        """
        if isinstance(row, DHRow):
            return row
        if isinstance(row, Mapping):
            unknown = set(row) - {"d", "a", "alpha", "theta"}
            missing = {"d", "a", "alpha"} - set(row)
            if unknown or missing:
                bad = sorted(unknown or missing)
                raise RobotError(
                    f"DH row {index}: {'unknown' if unknown else 'missing'} key(s) "
                    f"{', '.join(bad)} (valid: d, a, alpha, theta)"
                )
            return cls(
                float(row["d"]), float(row["a"]), float(row["alpha"]), float(row.get("theta", 0))
            )
        values = np.asarray(row, dtype=float)
        if values.ndim != 1 or len(values) not in (3, 4):
            raise ShapeError(
                f"rows[{index}]", "(d, a, alpha) or (d, a, alpha, theta)", values.shape
            )
        return cls(*(float(v) for v in values))


def _rz(angle: float) -> pin.SE3:
    return pin.SE3(pin.utils.rotate("z", angle), np.zeros(3))


def _rx(angle: float) -> pin.SE3:
    return pin.SE3(pin.utils.rotate("x", angle), np.zeros(3))


def _tr(x: float, z: float) -> pin.SE3:
    return pin.SE3(np.eye(3), np.array([x, 0.0, z]))


def dh_transforms(
    rows: Sequence[Any], convention: str = "standard"
) -> tuple[list[pin.SE3], list[np.ndarray]]:
    """Fixed transforms between the joints, and their corner points.

    Returns:
        ``(transforms, corners)``: ``n + 1`` placements, base to joint 1, joint
        i's body to joint i+1, joint n's body to the tip; and for each one the
        point where its translation turns from the first axis to the second
        (in the same body frame), for drawing the link.

    Raises:
        RobotError: If the convention is unknown or the table is empty.
    """
    if convention not in DH_CONVENTIONS:
        raise RobotError(
            f"unknown DH convention {convention!r} (valid: {', '.join(DH_CONVENTIONS)})"
        )
    table = [DHRow.parse(row, i) for i, row in enumerate(rows)]
    if not table:
        raise RobotError("a DH table needs at least one row")
    transforms, corners = [], []
    if convention == "standard":
        transforms.append(_rz(table[0].theta))
        corners.append(np.zeros(3))
        for i, row in enumerate(table):
            after = _tz_x(row.d, row.a) * _rx(row.alpha)
            if i + 1 < len(table):
                after = after * _rz(table[i + 1].theta)
            transforms.append(after)
            corners.append(np.array([0.0, 0.0, row.d]))
    else:
        for row in table:
            before = _rx(row.alpha) * _tr(row.a, 0.0) * _rz(row.theta) * _tr(0.0, row.d)
            transforms.append(before)
            corners.append(np.array([row.a, 0.0, 0.0]))
        transforms.append(pin.SE3.Identity())
        corners.append(np.zeros(3))
    return transforms, corners


def _tz_x(d: float, a: float) -> pin.SE3:
    """:math:`T_z(d) T_x(a)`."""
    return _tr(a, d)


def _number(x: float) -> str:
    return repr(float(x)) if abs(x) > 1e-15 else "0"


def _origin(placement: pin.SE3) -> str:
    xyz = " ".join(_number(v) for v in placement.translation)
    rpy = " ".join(_number(v) for v in pin.rpy.matrixToRpy(placement.rotation))
    return f'<origin xyz="{xyz}" rpy="{rpy}"/>'


def _capsules(start: np.ndarray, end: np.ndarray, radius: float) -> list[str]:
    """Visual and collision elements of a capsule from ``start`` to ``end``."""
    length = float(np.linalg.norm(end - start))
    if length < 1e-9 or radius <= 0:
        return []
    axis = (end - start) / length
    middle = pin.SE3(rotation_z_to(axis), (start + end) / 2)
    cylinder = (
        f'<geometry><cylinder radius="{_number(radius)}" length="{_number(length)}"/></geometry>'
    )
    sphere = f'<geometry><sphere radius="{_number(radius)}"/></geometry>'
    return [
        f"<visual>{_origin(middle)}{cylinder}</visual>",
        f"<collision>{_origin(middle)}{cylinder}</collision>",
        f"<collision>{_origin(pin.SE3(np.eye(3), start))}{sphere}</collision>",
        f"<collision>{_origin(pin.SE3(np.eye(3), end))}{sphere}</collision>",
    ]


def _limits(value: Any, n: int, name: str, default: float) -> np.ndarray:
    arr = np.asarray(default if value is None else value, dtype=float)
    if arr.ndim == 0:
        return np.full(n, float(arr))
    if arr.shape != (n,):
        raise ShapeError(name, f"({n},) or a scalar", arr.shape)
    return arr


def from_dh(
    rows: Sequence[Any],
    convention: str = "standard",
    name: str = "dh_arm",
    lower: Sequence[float] | float | None = None,
    upper: Sequence[float] | float | None = None,
    radius: float = 0.03,
    tip: str = "tip",
) -> str:
    """URDF text of a serial arm of revolute joints given by a DH table.

    Joints are named ``joint1`` .. ``jointN``, the bodies ``link1`` ..
    ``linkN`` (``base`` before them) and the tip frame is DH frame n.

    Args:
        rows: The table: per joint a mapping with keys ``d``, ``a``,
            ``alpha`` and optionally ``theta`` (offset), or a sequence
            ``(d, a, alpha[, theta])``. Lengths [m], angles [rad].
        convention: ``"standard"`` or ``"modified"`` (see module docstring).
        name: The robot's name.
        lower: Lower joint limits [rad] (per joint or one number; default -pi).
        upper: Upper joint limits [rad] (default pi).
        radius: Capsule radius of the links' collision geometry [m]; 0 for none.
        tip: Name of the tip frame.

    Returns:
        The URDF XML (load it with :func:`ftp.model.loaders.load_urdf_string`).

    Raises:
        RobotError: If the convention or a row key is unknown.
        ShapeError: If a row or a limit vector has the wrong length.
    """
    transforms, corners = dh_transforms(rows, convention)
    n = len(transforms) - 1
    low = _limits(lower, n, "lower", -np.pi)
    high = _limits(upper, n, "upper", np.pi)
    bodies = ["base", *(f"link{i}" for i in range(1, n + 1))]
    lines = ['<?xml version="1.0"?>', f'<robot name="{name}">']
    for body, placement, corner in zip(bodies, transforms, corners):
        geometry = _capsules(np.zeros(3), corner, radius)
        geometry += _capsules(corner, np.asarray(placement.translation), radius)
        inertial = (
            '<inertial><mass value="1"/>'
            '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>'
        )
        lines.append(f'  <link name="{body}">{inertial}{"".join(geometry)}</link>')
    lines.append(f'  <link name="{tip}"/>')
    for i in range(n):
        lines.append(
            f'  <joint name="joint{i + 1}" type="revolute"><parent link="{bodies[i]}"/>'
            f'<child link="{bodies[i + 1]}"/>{_origin(transforms[i])}<axis xyz="0 0 1"/>'
            f'<limit lower="{_number(low[i])}" upper="{_number(high[i])}" '
            'effort="100" velocity="2"/></joint>'
        )
    lines.append(
        f'  <joint name="{tip}_joint" type="fixed"><parent link="{bodies[-1]}"/>'
        f'<child link="{tip}"/>{_origin(transforms[-1])}</joint>'
    )
    lines.append("</robot>")
    return "\n".join(lines) + "\n"
