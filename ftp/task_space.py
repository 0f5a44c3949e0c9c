"""Task spaces: which part of the tip pose the Cartesian path prescribes.

A task space maps the tip pose to task coordinates of dimension ``m`` and the
6-row world-aligned tip Jacobian to the ``m``-row task Jacobian:

- ``"xy"``: planar position, :math:`x = (p_x, p_y)`, ``m = 2``;
- ``"xyz"``: position, :math:`x = p`, ``m = 3``;
- ``"pose"``: position and a fixed tool orientation :math:`R_d`,
  ``m = 6``; the orientation error is :math:`\\phi = \\log(R_d R^T)` (world frame).

The task Jacobian is the matching rows of the world-aligned tip Jacobian. For
the positions it is the exact derivative of :math:`-e`. For the pose's
orientation rows the exact derivative is :math:`J_r^{-1}(\\phi)\\, J_{ang}`
(:math:`J_r^{-1}` the inverse right Jacobian of SO(3)): the two agree exactly
where the orientation error vanishes, that is on the preimage, where the
planner evaluates it, and to first order in :math:`|\\phi|` elsewhere, which is
enough for the damped Newton and resolution steps that drive :math:`\\phi` to
zero (``tests/test_kinematics.py`` checks both statements by finite
differences).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

__all__ = ["TaskSpace", "TASK_SPACES"]

TASK_SPACES = ("xy", "xyz", "pose")


@dataclass(frozen=True)
class TaskSpace:
    """A task space and, for ``"pose"``, the fixed tool orientation.

    Attributes:
        name: One of :data:`TASK_SPACES`.
        rotation_tool_world: Desired tip orientation for ``"pose"``, (3, 3).
    """

    name: str
    rotation_tool_world: np.ndarray | None = None

    @property
    def dim(self) -> int:
        """Task dimension ``m``."""
        return {"xy": 2, "xyz": 3, "pose": 6}[self.name]

    @property
    def position_dim(self) -> int:
        """Number of task coordinates that are positions [m]."""
        return 2 if self.name == "xy" else 3

    def error(
        self,
        tip_rotation_world: np.ndarray,
        tip_position_world: np.ndarray,
        target: np.ndarray,
    ) -> np.ndarray:
        """Task-space error :math:`e = x_d - x(\\theta)` for a batch.

        Args:
            tip_rotation_world: Tip orientations, (N, 3, 3).
            tip_position_world: Tip positions [m], (N, 3).
            target: Target task coordinates (position part), shape
                ``(position_dim,)`` or ``(N, position_dim)``.

        Returns:
            Errors, shape (N, m): position [m], then orientation [rad].
        """
        pos_err = target - tip_position_world[:, : self.position_dim]
        if self.name != "pose":
            return pos_err
        assert self.rotation_tool_world is not None
        rel = self.rotation_tool_world @ np.transpose(tip_rotation_world, (0, 2, 1))
        rot_err = Rotation.from_matrix(rel).as_rotvec()
        return np.concatenate([pos_err, rot_err], axis=1)

    def jacobian(self, jacobian_world: np.ndarray) -> np.ndarray:
        """Task Jacobian (N, m, n) from the world-aligned 6-row Jacobian."""
        if self.name == "xy":
            return jacobian_world[:, :2, :]
        if self.name == "xyz":
            return jacobian_world[:, :3, :]
        return jacobian_world
