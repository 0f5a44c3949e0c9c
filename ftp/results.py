"""Plan results on disk: trajectory CSV, summary JSON, sets NPZ, figures and manifest.

A result directory describes itself: ``task.json`` is the task as planned
(steps and settings filled in, robot file paths made absolute) and
``robot.urdf`` the exact URDF the planner loaded. ``ftp verify DIR`` rebuilds
the robot from the task's own robot file (so meshes next to it still
resolve) and refuses to go on if that file no longer expands to
``robot.urdf``.

The directory is written as a set. ``manifest.json`` lists every file of the
plan with its SHA-256 digest and size::

    {"format": "ftp-result/1",
     "files": {"plan.npz": {"sha256": "<64 hex>", "bytes": 12345}, ...}}

:func:`save_plan` removes ``verify.json`` and then ``manifest.json`` before it
moves any new file in, and moves the new manifest in last; a reader that
finds a manifest therefore finds the files it describes (or a digest that
does not match). :func:`load_saved_plan` checks ``plan.npz``, ``task.json``,
``robot.urdf`` and ``trajectory.csv`` against it, and reads the trajectory
from ``trajectory.csv`` (the file a controller runs), validated against the
robot's joint names and the plan's step times. :func:`save_verification`
writes ``verify.json`` (last) with the digests of the manifest and of the
trajectory verified, so :func:`load_verification` can tell a verification of
another plan. Writers hold :func:`ftp.io.dir_lock`.

Every file is read as data that may be hostile (a directory can carry a
manifest of its own making): each read is bounded, JSON nesting is bounded,
and ``plan.npz`` is opened member by member with :func:`ftp.bounded.read_npz`
against limits derived from the saved task (its steps) and ``summary.json``
(its joints, samples and regions per step), never with :func:`numpy.load`.
"""

from __future__ import annotations

import copy
import csv
import io
import math
import sys
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any, NamedTuple, cast

import numpy as np

from .bounded import (
    MAX_NPY_HEADER_BYTES,
    MAX_NPZ_MEMBER_BYTES,
    ArraySpec,
    parse_json,
    read_bounded,
    read_npz,
)
from .exceptions import FtpError, ResultFileError
from .io import csv_bytes, dir_lock, json_bytes, npz_bytes, sha256_hex, write_files
from .model.robot import Robot
from .model.self_collision import MAX_SRDF_BYTES
from .planner import Budget, Plan, PlanningProblem
from .preimage.base import stack_plan_arrays
from .task import Task, parse_task

__all__ = [
    "MANIFEST",
    "MANIFEST_FORMAT",
    "VERIFY_FILES",
    "Prediction",
    "SavedPlan",
    "plan_arrays",
    "save_plan",
    "load_plan_arrays",
    "load_saved_plan",
    "manifest_bytes",
    "save_verification",
    "load_verification",
]

MANIFEST = "manifest.json"
MANIFEST_FORMAT = "ftp-result/1"
TIME_TOLERANCE_S = 1e-9  # trajectory.csv times against the plan's step times
MANIFEST_MAX_BYTES = 1 << 20
TASK_MAX_BYTES = 16 << 20  # task.json
SUMMARY_MAX_BYTES = 64 << 20  # summary.json
URDF_MAX_BYTES = 64 << 20  # robot.urdf
VERIFY_MAX_BYTES = 64 << 20  # verify.json and each verification figure
MAX_TASK_SPACE_COLUMNS = 16  # targets (P, m)
MAX_JOINT_NAME_CHARS = 256
PLAN_FILES = (
    "trajectory.csv",
    "plan.npz",
    "task.json",
    "robot.urdf",
    "robot.srdf",
    "summary.json",
    "best_effort.png",
)


VERIFY_FILES = (
    "verify.json",
    "verify_errors.png",
    "verify_tolerated.png",
    "failure_joints.png",
    "failure_error.png",
)


def task_document(task: Task) -> dict[str, Any]:
    """The task as a JSON-ready table that :func:`ftp.task.parse_task` reads back.

    Raises:
        FtpError: If the task was not parsed from a table (built in code).
    """
    if task.document is None:
        raise FtpError(f"task {task.name!r} was built in code; parse it from a table to save it")
    doc = copy.deepcopy(task.document)
    doc["name"] = task.name
    doc["robot"] = {task.robot.source: task.robot.location, "tip": task.robot.tip}
    if task.robot.package_dirs:
        doc["robot"]["package_dirs"] = list(task.robot.package_dirs)
    if task.robot.srdf:
        doc["robot"]["srdf"] = task.robot.srdf
    if task.robot.args:
        doc["robot"]["args"] = dict(task.robot.args)
    if task.robot.trusted:  # a record only: reloading trusts by --trust-robot-files alone
        doc["robot"]["trusted"] = True
    doc.setdefault("task", {})["steps"] = task.steps
    doc["planner"] = asdict(task.settings)
    doc["controller"] = asdict(task.controller)
    doc.pop("failures", None)
    if task.failure_rates is not None:
        doc["failures"] = {"rate": list(task.failure_rates)}
    return doc


def plan_arrays(plan: Plan) -> dict[str, np.ndarray]:
    """Every set of the plan as flat arrays (for ``plan.npz``).

    Samples of all steps are stacked; step ``k`` owns rows
    ``step_offsets[k]:step_offsets[k + 1]``.
    """
    sets = plan.sets
    step_offsets = np.concatenate([[0], np.cumsum([s.preimage.size for s in sets])])
    regions = [
        (r.step, r.index, r.component, int(r.samples[0]), r.size, int(r.whole_loop))
        for step in plan.regions
        for r in step
    ]
    edges = [(a[0], a[1], b[1]) for a, b in plan.graph.edges()]
    arrays: dict[str, np.ndarray] = {
        "times": plan.times,
        "targets": plan.targets,
        "joint_names": np.array(plan.joint_names),
        "step_offsets": step_offsets,
        "postures": np.vstack([s.preimage.postures for s in sets]),
        "component": np.concatenate([s.preimage.component_of for s in sets]),
        "in_s": np.hstack([s.in_s for s in sets]),
        "tolerance": np.hstack([s.tolerance for s in sets]),
        "acceptable": np.concatenate([s.acceptable for s in sets]),
        "regions": np.array(regions, dtype=int).reshape(-1, 6),
        "edges": np.array(edges, dtype=int).reshape(-1, 3),
        "fault_tolerant": np.array(plan.fault_tolerant),
    }
    # the preimages' own: alpha (r = 1), or triangles indexing the stacked
    # postures and their triangle_offsets (r = 2)
    arrays.update(stack_plan_arrays([s.preimage for s in sets], step_offsets))
    if plan.trajectory is not None:
        arrays["trajectory"] = plan.trajectory
    if plan.region_path is not None:
        arrays["region_path"] = np.array(plan.region_path, dtype=int)
    return arrays


def manifest_bytes(files: Mapping[str, bytes]) -> bytes:
    """``manifest.json`` for a set of result files: each one's SHA-256 and size."""
    listed = {
        name: {"sha256": sha256_hex(content), "bytes": len(content)}
        for name, content in sorted(files.items())
    }
    return json_bytes({"format": MANIFEST_FORMAT, "files": listed})


def save_plan(plan: Plan, out_dir: str | Path, figures: bool = True) -> list[Path]:
    """Write the plan's result files into ``out_dir`` as one set.

    Files: ``trajectory.csv`` (when one was found), ``summary.json``,
    ``plan.npz``, ``task.json``, ``robot.urdf``, the PNG figures and, last,
    ``manifest.json`` with the digest of each. The verification files of an
    earlier plan and its files this plan does not write are removed before
    the first new file is moved in.

    Returns:
        The files written.

    Raises:
        ResultBusy: If another process is writing ``out_dir``.
    """
    files: dict[str, bytes] = {}
    if plan.trajectory is not None:
        rows = np.column_stack([plan.times, plan.trajectory])
        files["trajectory.csv"] = csv_bytes(["t", *plan.joint_names], rows)
    files["plan.npz"] = npz_bytes(**plan_arrays(plan))
    if figures:
        from .viz.figures import plan_figures

        files.update(plan_figures(plan))
    if plan.task.document is not None:
        files["task.json"] = json_bytes(task_document(plan.task))
        urdf_text = plan.problem.robot.urdf_text
        if urdf_text:
            files["robot.urdf"] = urdf_text.encode()
        if plan.task.robot.srdf:  # the self pairs' source travels with the URDF
            files["robot.srdf"] = read_bounded(plan.task.robot.srdf, MAX_SRDF_BYTES, "an SRDF")
    files["summary.json"] = json_bytes(plan.summary())
    files[MANIFEST] = manifest_bytes(files)
    with dir_lock(out_dir) as out:
        earlier = _listed_files(out)
        stale = [
            name
            for name in (*VERIFY_FILES[1:], *PLAN_FILES, *earlier)
            if name not in files and name != MANIFEST
        ]
        # the certificate first, then the index: no reader sees either beside new files
        return write_files(out, files, remove=["verify.json", MANIFEST, *stale])


def _listed_files(out: Path) -> list[str]:
    """The plain file names an earlier manifest here lists (best effort)."""
    try:
        doc = parse_json(out / MANIFEST, read_bounded(out / MANIFEST, MANIFEST_MAX_BYTES, ""))
        listed = doc["files"]
        return [n for n in listed if isinstance(n, str) and n == Path(n).name]
    except (FtpError, KeyError, TypeError):
        return []


@dataclass(frozen=True)
class _PlanSize:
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
        """What each member of ``plan.npz`` may be (see :func:`plan_arrays`)."""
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
            "fault_tolerant": ArraySpec(b, 1, 0),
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


def _plan_size(path: Path, doc: Any, steps: int) -> _PlanSize:
    """The sizes ``summary.json`` (already parsed) records, checked against the task's steps."""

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
    return _PlanSize(steps, len(joints), sum(samples), sum(regions), edges)


def _steps_of(path: Path, doc: Any) -> int:
    """The steps P of a ``task.json`` (already parsed), for the limits on ``plan.npz``."""
    steps = doc.get("task", {}).get("steps") if isinstance(doc, dict) else None
    if isinstance(doc, dict) and not isinstance(doc.get("task", {}), dict):
        steps = None
    if type(steps) is not int or not 0 < steps <= 10_000_000:
        raise ResultFileError(path, "[task.steps] must be a positive whole number")
    return steps


def load_plan_arrays(out_dir: str | Path) -> dict[str, np.ndarray]:
    """``plan.npz`` of a result directory, digests unchecked (see :func:`load_saved_plan`).

    The archive is read within the limits its ``task.json`` and
    ``summary.json`` set, like :func:`load_saved_plan` reads it.

    Raises:
        ResultFileError: If a file is missing, too large or malformed.
    """
    out = Path(out_dir)
    task_doc = parse_json(
        out / "task.json", read_bounded(out / "task.json", TASK_MAX_BYTES, "task.json")
    )
    summary = out / "summary.json"
    size = _plan_size(
        summary,
        parse_json(summary, read_bounded(summary, SUMMARY_MAX_BYTES, "summary.json")),
        _steps_of(out / "task.json", task_doc),
    )
    path = out / "plan.npz"
    data = read_bounded(path, size.npz_limit(), "plan of this task")
    return read_npz(path, data, size.specs())


class Prediction(NamedTuple):
    """What the planner predicted a best-effort trajectory tolerates (``summary.json``).

    Attributes:
        overall: Rate-weighted share of (joint, instant) failures, in [0, 1].
        per_joint: Share of each joint's failure instants (n,), in [0, 1].
    """

    overall: float
    per_joint: tuple[float, ...]


def _prediction(path: Path, doc: Any, joint_names: list[str]) -> Prediction | None:
    """``predicted_tolerated`` of a (parsed) ``summary.json``, checked, or ``None``."""
    value = doc.get("predicted_tolerated") if isinstance(doc, dict) else None
    if value is None:
        return None

    def share(x: Any) -> bool:
        return isinstance(x, (int, float)) and not isinstance(x, bool) and 0 <= x <= 1

    per_joint = value.get("per_joint") if isinstance(value, dict) else None
    if not (
        isinstance(value, dict)
        and share(value.get("overall"))
        and isinstance(per_joint, dict)
        and list(per_joint) == joint_names
        and all(share(x) for x in per_joint.values())
    ):
        raise ResultFileError(
            path,
            "[predicted_tolerated] must be {overall: share, per_joint: {joint: share}} "
            f"with shares in [0, 1] and the joints {', '.join(joint_names)}",
        )
    return Prediction(float(value["overall"]), tuple(float(x) for x in per_joint.values()))


@dataclass(frozen=True)
class SavedPlan:
    """What a result directory holds for execution and verification.

    Attributes:
        problem: The task as planned and its robot, built once.
        times: Step times (P,) [s], as ``trajectory.csv`` gives them (the
            plan's own when there is no trajectory).
        trajectory: The fault-tolerant trajectory (P, n) [rad] read from
            ``trajectory.csv``, or ``None``.
        fault_tolerant: The planner's verdict.
        manifest_sha256: SHA-256 of the ``manifest.json`` the files were
            checked against.
        trajectory_sha256: SHA-256 of ``trajectory.csv``, or ``None``.
        predicted_tolerated: For a best-effort trajectory, the share of
            failures the planner predicted it tolerates (rate-weighted) and
            per joint, from ``summary.json``; ``None`` otherwise.
    """

    problem: PlanningProblem
    times: np.ndarray
    trajectory: np.ndarray | None
    fault_tolerant: bool
    manifest_sha256: str = ""
    trajectory_sha256: str | None = None
    predicted_tolerated: Prediction | None = None

    @property
    def task(self) -> Task:
        """The task as planned."""
        return self.problem.task


def _read_manifest(out: Path) -> tuple[dict[str, dict[str, Any]], str]:
    """The files ``manifest.json`` lists and the manifest's own digest."""
    path = out / MANIFEST
    if not path.is_file():
        if not (out / "plan.npz").is_file():
            raise FtpError(f"{out}: no plan.npz here (valid: a directory written by ftp plan)")
        raise ResultFileError(
            path,
            "missing: the directory was written by an older ftp or its writing was "
            "interrupted; plan again",
        )
    data = read_bounded(path, MANIFEST_MAX_BYTES, "a manifest")
    doc = parse_json(path, data)
    if not isinstance(doc, dict) or doc.get("format") != MANIFEST_FORMAT:
        found = doc.get("format") if isinstance(doc, dict) else None
        raise ResultFileError(path, f"format is {found!r}", [MANIFEST_FORMAT])
    listed = doc.get("files")
    ok = isinstance(listed, dict) and all(
        isinstance(entry, dict)
        and isinstance(entry.get("sha256"), str)
        and type(entry.get("bytes")) is int
        and entry["bytes"] >= 0
        for entry in listed.values()
    )
    if not ok:
        raise ResultFileError(path, "files must map each name to {sha256, bytes}")
    return cast(dict[str, dict[str, Any]], listed), sha256_hex(data)


def _check_digest(path: Path, data: bytes, entry: Mapping[str, Any]) -> str:
    digest = sha256_hex(data)
    if digest != entry["sha256"]:
        raise ResultFileError(
            path,
            f"changed since it was planned (SHA-256 {digest[:12]}..., manifest.json lists "
            f"{str(entry['sha256'])[:12]}...); plan again",
        )
    return digest


def _read_listed(
    out: Path, name: str, listed: Mapping[str, Mapping[str, Any]], limit: int
) -> bytes | None:
    """A file the manifest lists, checked against its digest; ``None`` if not listed.

    Files larger than ``limit`` [bytes] are refused unread, whatever the
    manifest lists.
    """
    path = out / name
    if name not in listed:
        if path.exists():
            raise ResultFileError(path, f"not listed in {MANIFEST}: not written with this plan")
        return None
    if not path.is_file():
        raise ResultFileError(path, f"missing (listed in {MANIFEST})")
    entry = listed[name]
    if entry["bytes"] > limit:
        raise ResultFileError(
            path, f"{MANIFEST} lists {entry['bytes']} bytes, more than the {limit} it may have"
        )
    size = path.stat().st_size
    if size != entry["bytes"]:
        raise ResultFileError(
            path,
            f"changed since it was planned ({size} bytes, {MANIFEST} lists {entry['bytes']}); "
            "plan again",
        )
    data = read_bounded(path, int(entry["bytes"]), f"size {MANIFEST} lists")
    _check_digest(path, data, entry)
    return data


def _parse_trajectory(
    path: Path, data: bytes, joint_names: Sequence[str], times: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Times (P,) and joint values (P, n) of ``trajectory.csv``, validated.

    The header must be ``t,<joint names>`` in the robot's order, every row
    ``1 + n`` finite numbers, and the times the plan's step times.
    """
    expected = ["t", *joint_names]
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ResultFileError(path, f"not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    try:
        rows = list(csv.reader(io.StringIO(text, newline="")))
    except csv.Error as exc:
        raise ResultFileError(path, f"not CSV: {exc}") from None
    if not rows:
        raise ResultFileError(path, "empty (valid header: " + ",".join(expected) + ")")
    if rows[0] != expected:
        raise ResultFileError(
            path,
            f"header {','.join(rows[0])!r} does not match the robot's joints",
            [",".join(expected)],
        )
    body = rows[1:]
    if len(body) != len(times):
        raise ResultFileError(path, f"{len(body)} rows, the plan has {len(times)} steps")
    values = np.empty((len(body), len(expected)))
    for r, row in enumerate(body):
        line = r + 2
        if len(row) != len(expected):
            raise ResultFileError(
                path, f"line {line}: {len(row)} columns, expected {len(expected)}"
            )
        for c, cell in enumerate(row):
            try:
                x = float(cell)
            except ValueError:
                raise ResultFileError(
                    path, f"line {line}, column {expected[c]}: {cell!r} is not a number"
                ) from None
            if not math.isfinite(x):
                raise ResultFileError(
                    path, f"line {line}, column {expected[c]}: {cell!r} is not finite"
                )
            values[r, c] = x
    t = values[:, 0]
    back = np.flatnonzero(np.diff(t) <= 0)
    if back.size:
        raise ResultFileError(
            path, f"line {int(back[0]) + 3}, column t: times must increase strictly"
        )
    off = np.flatnonzero(np.abs(t - times) > TIME_TOLERANCE_S)
    if off.size:
        k = int(off[0])
        raise ResultFileError(
            path,
            f"line {k + 2}, column t: {float(t[k])!r} s is not the plan's step time "
            f"{float(times[k])!r} s",
        )
    return t, values[:, 1:]


def _trajectory_limit(joint_names: Sequence[str], steps: int) -> int:
    """The largest ``trajectory.csv`` a plan of ``steps`` rows can have [bytes]."""
    header = len(",".join(["t", *joint_names])) + 2
    return header + steps * (len(joint_names) + 1) * 32 + 4096


#: The budget of a problem read back for verification or viewing, not planned again.
_NOT_PLANNED = Budget(max_memory_bytes=sys.float_info.max, max_evaluations=sys.float_info.max)


def _robot_from_directory(
    out: Path, doc: dict[str, Any], urdf_data: bytes | None, srdf_data: bytes | None
) -> Any:
    """``task.json``'s table with a URDF or xacro robot replaced by ``DIR/robot.urdf``.

    A directory may come from someone else, and its ``task.json`` can name any
    file as the robot: untrusted, the robot is rebuilt from the directory's
    own ``robot.urdf`` (the exact URDF that was planned, checked against the
    manifest; plain data, loaded with the safe mesh rules), so no file
    outside the directory is opened; its SRDF, if it had one, is
    ``DIR/robot.srdf`` (for an example-robot-data model too, which is loaded
    by name), and ``package_dirs`` are dropped. A malformed table is left for
    the parser to refuse.

    Raises:
        ResultFileError: If the robot is a file and ``robot.urdf`` (or its
            SRDF, ``robot.srdf``) is not listed.
    """
    robot = doc.get("robot") if isinstance(doc, dict) else None
    if not isinstance(robot, dict):
        return doc
    out = out.resolve()  # task.json's paths resolve against DIR itself: name them absolutely
    # package directories name places outside the directory: never taken from it
    saved = {k: v for k, v in robot.items() if k not in ("package_dirs", "trusted")}
    if {"urdf", "xacro"} & robot.keys():
        if urdf_data is None:
            raise ResultFileError(out / "robot.urdf", f"missing (not listed in {MANIFEST})")
        saved = {"urdf": str(out / "robot.urdf"), "tip": robot.get("tip")}
    if "srdf" in robot:
        if srdf_data is None:
            raise ResultFileError(out / "robot.srdf", f"missing (not listed in {MANIFEST})")
        saved["srdf"] = str(out / "robot.srdf")
    return {**doc, "robot": saved}


def _check_robot_unchanged(out: Path, task: Task, robot: Robot, urdf_data: bytes | None) -> None:
    """Trusted: the robot file ``task.json`` names must still give the URDF planned."""
    if urdf_data is not None and task.robot.source != "model":
        if robot.urdf_text != urdf_data.decode(errors="replace"):
            raise FtpError(
                f"{out}: the robot file {task.robot.location} changed since it was planned "
                "(its URDF differs from robot.urdf here); plan again"
            )


def load_saved_plan(out_dir: str | Path, trust_robot_files: bool = False) -> SavedPlan:
    """Read a result directory written by :func:`save_plan`, checked as a set.

    Untrusted (the default), a URDF or xacro robot is rebuilt from the
    directory's own ``robot.urdf`` with the safe rules and no file outside the
    directory is opened; with ``trust_robot_files`` the robot file
    ``task.json`` names is loaded again and must give the URDF planned. A
    ``trusted`` recorded in ``task.json`` is ignored (the directory may come
    from someone else).

    Every file ``manifest.json`` lists among ``plan.npz``, ``task.json``,
    ``robot.urdf`` and ``trajectory.csv`` must match its digest; the
    trajectory is the one in ``trajectory.csv``. A ``verify.json`` of another
    plan is removed.

    Raises:
        FtpError: If the directory, ``manifest.json``, ``plan.npz`` or
            ``task.json`` is missing or unreadable, a file changed since
            planning, or ``trajectory.csv`` is malformed (a
            :class:`~ftp.exceptions.ResultFileError` naming the file, line
            and column).
        ResultBusy: If another process is writing the directory.
    """
    with dir_lock(out_dir, create=False) as out:
        listed, manifest_digest = _read_manifest(out)
        for name in ("plan.npz", "task.json", "summary.json"):
            if name not in listed:
                raise ResultFileError(out / MANIFEST, f"does not list {name}")
        task_data = _read_listed(out, "task.json", listed, TASK_MAX_BYTES)
        summary_data = _read_listed(out, "summary.json", listed, SUMMARY_MAX_BYTES)
        assert task_data is not None and summary_data is not None
        doc = parse_json(out / "task.json", task_data)
        summary = parse_json(out / "summary.json", summary_data)
        size = _plan_size(out / "summary.json", summary, _steps_of(out / "task.json", doc))
        npz_data = _read_listed(out, "plan.npz", listed, size.npz_limit())
        urdf_data = _read_listed(out, "robot.urdf", listed, URDF_MAX_BYTES)
        srdf_data = _read_listed(out, "robot.srdf", listed, MAX_SRDF_BYTES)
        assert npz_data is not None
        npz_path = out / "plan.npz"
        arrays = read_npz(
            npz_path,
            npz_data,
            size.specs(),
            required=("times", "fault_tolerant"),
            read=("times", "fault_tolerant"),
        )
        times = arrays["times"].astype(float)
        fault_tolerant = bool(arrays["fault_tolerant"])
        if not np.all(np.isfinite(times)):
            raise ResultFileError(npz_path, "member 'times.npy': not all finite")
        if not trust_robot_files:
            doc = _robot_from_directory(out, doc, urdf_data, srdf_data)
        task = parse_task(doc, str(out / "task.json"), out)
        task = replace(task, robot=replace(task.robot, trusted=trust_robot_files))
        expected = task.times()
        if times.shape != expected.shape or not np.allclose(times, expected, rtol=0, atol=1e-9):
            raise ResultFileError(
                npz_path,
                f"member 'times.npy': not the task's {len(expected)} step times over "
                f"{task.duration:g} s (task.json)",
            )
        robot = task.build_robot()
        if trust_robot_files:
            _check_robot_unchanged(out, task, robot, urdf_data)
        names = list(robot.joint_names)
        predicted = _prediction(out / "summary.json", summary, names)
        csv_path = out / "trajectory.csv"
        trajectory = trajectory_digest = None
        if "trajectory.csv" in listed:
            if not csv_path.is_file():
                raise ResultFileError(csv_path, f"missing (listed in {MANIFEST})")
            data = read_bounded(
                csv_path, _trajectory_limit(names, len(times)), "trajectory of this plan"
            )
            times, trajectory = _parse_trajectory(csv_path, data, names, times)
            trajectory_digest = _check_digest(csv_path, data, listed["trajectory.csv"])
        elif csv_path.exists():
            raise ResultFileError(
                csv_path, f"not listed in {MANIFEST}: the plan found no trajectory"
            )
        _remove_stale_verification(out, manifest_digest)
        # not planned again here: the planning budget does not apply (the files are bounded)
        problem = PlanningProblem.from_task(task, robot=robot, budget=_NOT_PLANNED)
        return SavedPlan(
            problem,
            times,
            trajectory,
            fault_tolerant,
            manifest_digest,
            trajectory_digest,
            predicted,
        )


def _verification_of(out: Path, manifest_digest: str) -> dict[str, Any] | None:
    """``verify.json`` if it verified the plan with this manifest and its figures are whole."""
    path = out / "verify.json"
    try:
        doc = parse_json(path, read_bounded(path, VERIFY_MAX_BYTES, "a verification"))
    except FtpError:
        return None
    if not isinstance(doc, dict) or doc.get("manifest_sha256") != manifest_digest:
        return None
    figures = doc.get("figures")
    if not isinstance(figures, dict):
        return None
    for name, digest in figures.items():
        try:
            if name not in VERIFY_FILES or name == "verify.json":
                return None
            figure = read_bounded(out / name, VERIFY_MAX_BYTES, "a verification figure")
            if sha256_hex(figure) != digest:
                return None
        except FtpError:
            return None
    return doc


def _remove_stale_verification(out: Path, manifest_digest: str) -> None:
    if (out / "verify.json").exists() and _verification_of(out, manifest_digest) is None:
        for name in VERIFY_FILES:
            try:
                (out / name).unlink(missing_ok=True)
            except OSError:  # a directory we may only read: ignored all the same
                break


def load_verification(out_dir: str | Path) -> dict[str, Any] | None:
    """``verify.json`` of a result directory, if it verified the plan there now.

    Returns:
        The verification summary, or ``None`` when there is none, or it was
        written for another plan (its ``manifest_sha256`` or
        ``trajectory_sha256`` does not match), or a figure it lists changed.
    """
    out = Path(out_dir)
    try:
        listed, manifest_digest = _read_manifest(out)
    except FtpError:
        return None
    doc = _verification_of(out, manifest_digest)
    if doc is None:
        return None
    entry = listed.get("trajectory.csv")
    if entry is None or doc.get("trajectory_sha256") != entry["sha256"]:
        return None
    return doc


def save_verification(
    out_dir: str | Path,
    summary: Mapping[str, Any],
    figures: Mapping[str, bytes] | None = None,
    manifest_sha256: str | None = None,
) -> list[Path]:
    """Write ``verify.json`` and the verification figures as one set.

    ``verify.json`` gets ``manifest_sha256`` and ``trajectory_sha256`` (the
    digests of the plan and of the trajectory that was verified) and
    ``figures`` (name -> SHA-256); the earlier verification files are removed
    first and ``verify.json`` is moved in last.

    Args:
        out_dir: The result directory.
        summary: :meth:`ftp.execution.verification.Verification.summary`.
        figures: Figure name (one of :data:`VERIFY_FILES`) -> PNG bytes.
        manifest_sha256: The manifest digest of the plan that was verified
            (:attr:`SavedPlan.manifest_sha256`); ``None`` takes the one there.

    Raises:
        FtpError: If the directory holds no trajectory, or its plan changed
            since ``manifest_sha256`` was read.
        ResultBusy: If another process is writing the directory.
    """
    figures = dict(figures or {})
    unknown = [name for name in figures if name not in VERIFY_FILES[1:]]
    if unknown:
        raise FtpError(
            f"unknown verification figure {unknown[0]!r} (valid: {', '.join(VERIFY_FILES[1:])})"
        )
    with dir_lock(out_dir, create=False) as out:
        listed, digest = _read_manifest(out)
        if manifest_sha256 is not None and digest != manifest_sha256:
            raise ResultFileError(
                out / MANIFEST, "changed while the plan was verified (planned again?); verify again"
            )
        if "trajectory.csv" not in listed:
            raise FtpError(f"{out}: the plan found no fault-tolerant trajectory to verify")
        doc = {
            **summary,
            "manifest_sha256": digest,
            "trajectory_sha256": listed["trajectory.csv"]["sha256"],
            "figures": {name: sha256_hex(content) for name, content in figures.items()},
        }
        files = {**figures, "verify.json": json_bytes(doc)}
        return write_files(out, files, remove=list(VERIFY_FILES))
