"""The size limits of result files: what each file of a result directory may cost to read.

A result directory is data that may be hostile, so every file has a limit
checked before it is read: fixed ones for ``manifest.json``, ``task.json``,
``summary.json``, ``robot.urdf`` and the verification files, and for
``plan.npz`` and ``trajectory.csv`` limits derived from the saved task (its
steps) and ``summary.json`` (its joints, samples and regions per step).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

from ..bounded import MAX_NPY_HEADER_BYTES, MAX_NPZ_MEMBER_BYTES, ArraySpec
from ..exceptions import ResultFileError

__all__ = [
    "MANIFEST_MAX_BYTES",
    "TASK_MAX_BYTES",
    "SUMMARY_MAX_BYTES",
    "URDF_MAX_BYTES",
    "VERIFY_MAX_BYTES",
    "MAX_TASK_SPACE_COLUMNS",
    "MAX_JOINT_NAME_CHARS",
    "PlanSize",
    "plan_size",
    "steps_of",
    "trajectory_limit",
]

MANIFEST_MAX_BYTES = 1 << 20
TASK_MAX_BYTES = 16 << 20  # task.json
SUMMARY_MAX_BYTES = 64 << 20  # summary.json
URDF_MAX_BYTES = 64 << 20  # robot.urdf
VERIFY_MAX_BYTES = 64 << 20  # verify.json and each verification figure
MAX_TASK_SPACE_COLUMNS = 16  # targets (P, m)
MAX_JOINT_NAME_CHARS = 256


@dataclass(frozen=True)
class PlanSize:
    """How large the arrays of one plan may be, from its task and ``summary.json``.

    Attributes:
        steps: Path samples P (the task's).
        joints: Joints n.
        samples: Preimage samples of all steps.
        regions: Regions of all steps.
        edges: Most edges between regions of consecutive steps.
    """

    steps: int
    joints: int
    samples: int
    regions: int
    edges: int

    def specs(self) -> dict[str, ArraySpec]:
        """What each member of ``plan.npz`` may be (see :func:`ftp.results.plan_arrays`)."""
        p, n, s = self.steps, self.joints, self.samples
        f, i, b = "f", "iu", "b"
        return {
            "times": ArraySpec(f, p, 1),
            "targets": ArraySpec(f, p * MAX_TASK_SPACE_COLUMNS, 2),
            "joint_names": ArraySpec("U", n, 1, max_itemsize=4 * MAX_JOINT_NAME_CHARS),
            "step_offsets": ArraySpec(i, p + 1, 1),
            "postures": ArraySpec(f, s * n, 2, n),
            "component": ArraySpec(i, s, 1),
            "in_s": ArraySpec(b, n * s, 2),
            "tolerance": ArraySpec(f, n * s, 2),
            "acceptable": ArraySpec(b, s, 1),
            "regions": ArraySpec(i, 6 * self.regions, 2, 6),
            "edges": ArraySpec(i, 3 * self.edges, 2, 3),
            "found": ArraySpec(b, 1, 0),
            "fault_tolerant": ArraySpec(b, 1, 0),  # ``found``, as written before it existed
            "alpha": ArraySpec(f, s, 1),  # curves (r = 1)
            # surfaces (r = 2): a triangulated surface has about 2 triangles a vertex
            "triangles": ArraySpec(i, 3 * (4 * s + p), 2, 3),
            "triangle_offsets": ArraySpec(i, p + 1, 1),
            "trajectory": ArraySpec(f, p * n, 2, n),
            "region_path": ArraySpec(i, 2 * p, 2, 2),
        }

    def npz_limit(self) -> int:
        """Largest ``plan.npz`` these arrays can make [bytes] (deflate never grows much)."""
        members = [
            min(MAX_NPZ_MEMBER_BYTES, MAX_NPY_HEADER_BYTES + spec.max_elements * spec.max_itemsize)
            for spec in self.specs().values()
        ]
        return sum(m + m // 64 + 1024 for m in members) + 65536


def plan_size(path: Path, doc: Any, steps: int) -> PlanSize:
    """The sizes ``summary.json`` (already parsed) records, checked against the task's steps.

    Raises:
        ResultFileError: If its joints or per-step counts are malformed.
    """

    def counts(field: str) -> list[int]:
        value = doc.get(field) if isinstance(doc, dict) else None
        if not (
            isinstance(value, list)
            and len(value) <= steps
            and all(type(x) is int and 0 <= x <= MAX_NPZ_MEMBER_BYTES for x in value)
        ):
            raise ResultFileError(
                path, f"[{field}] must be a list of at most {steps} counts (one a step)"
            )
        return cast(list[int], value)

    joints = doc.get("joints") if isinstance(doc, dict) else None
    if not (
        isinstance(joints, list)
        and 0 < len(joints) <= 1024
        and all(isinstance(j, str) and len(j) <= MAX_JOINT_NAME_CHARS for j in joints)
    ):
        raise ResultFileError(path, "[joints] must be a list of joint names")
    samples = counts("preimage_samples_per_step")
    regions = counts("regions_per_step")
    edges = sum(a * b for a, b in zip(regions, regions[1:]))
    return PlanSize(steps, len(joints), sum(samples), sum(regions), edges)


def steps_of(path: Path, doc: Any) -> int:
    """The steps P of a ``task.json`` (already parsed), for the limits on ``plan.npz``.

    Raises:
        ResultFileError: If ``[task.steps]`` is not a positive whole number.
    """
    table = doc.get("task") if isinstance(doc, dict) else None
    steps = table.get("steps") if isinstance(table, dict) else None
    if type(steps) is not int or not 0 < steps <= 10_000_000:
        raise ResultFileError(path, "[task.steps] must be a positive whole number")
    return steps


def trajectory_limit(joint_names: Sequence[str], steps: int) -> int:
    """The largest ``trajectory.csv`` a plan of ``steps`` rows can have [bytes]."""
    header = len(",".join(["t", *joint_names])) + 2
    return header + steps * (len(joint_names) + 1) * 32 + 4096
