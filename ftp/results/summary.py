"""``summary.json`` read back: every field :meth:`ftp.Plan.summary` writes, of its type.

The file passed its digest before it is parsed, but a directory can come
with a manifest of its own making: a reader takes nothing from it on
trust, so each field is checked for its JSON type (``"steps": "20"`` is
refused, not read as 20) and the counts per step against the task's steps.
Fields a newer ftp may add are left alone.

``found`` (the planner found a candidate), ``certified`` (it passed failure
injection) and ``fault_tolerant`` (both) must agree. A ``summary.json``
written before ``found`` existed has none: its ``fault_tolerant`` was the
planner's verdict, a candidate found, certified or not; :func:`found_of`
reads either, so such directories are still verified.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..exceptions import ResultFileError

__all__ = ["SUMMARY_FIELDS", "check_summary", "found_of"]


def _whole(x: Any) -> bool:
    return type(x) is int and x >= 0


def _number(x: Any) -> bool:
    return type(x) in (int, float) and math.isfinite(x)


def _counts(x: Any) -> bool:
    return isinstance(x, list) and all(_whole(v) for v in x)


def _names(x: Any) -> bool:
    return isinstance(x, list) and all(isinstance(v, str) for v in x)


def _table(x: Any) -> bool:
    return isinstance(x, dict)


#: The fields of ``summary.json`` that every plan writes: name -> (check, what it must be).
SUMMARY_FIELDS: dict[str, tuple[Callable[[Any], bool], str]] = {
    "task": (lambda x: isinstance(x, str), "a string"),
    "fault_tolerant": (lambda x: type(x) is bool, "true or false"),
    "steps": (_whole, "a whole number"),
    "joints": (_names, "a list of joint names"),
    "regions_per_step": (_counts, "a list of counts"),
    "max_regions": (_whole, "a whole number"),
    "preimage_components_per_step": (_counts, "a list of counts"),
    "preimage_samples_per_step": (_counts, "a list of counts"),
    "acceptable_per_step": (_counts, "a list of counts"),
    "tolerant_per_joint_step": (
        lambda x: _table(x) and all(_counts(v) for v in x.values()),
        "a table of joint -> list of counts",
    ),
    "alternate_trajectory_steps": (_whole, "a whole number"),
    "elapsed_s": (_number, "a finite number"),
    "timings_s": (
        lambda x: _table(x) and all(_number(v) for v in x.values()),
        "a table of finite numbers",
    ),
    "settings": (_table, "a table"),
    "certified": (lambda x: type(x) is bool, "true or false"),
    "certification": (lambda x: x is None or _table(x), "a table or null"),
}

#: Fields only some plans write (blocked or best-effort ones).
_OPTIONAL_FIELDS: dict[str, tuple[Callable[[Any], bool], str]] = {
    "found": (lambda x: type(x) is bool, "true or false"),  # absent before it existed
    "blocking": (_table, "a table"),
    "refinements": (lambda x: isinstance(x, list), "a list"),
    "best_effort": (lambda x: type(x) is bool, "true or false"),
    "failure_rates": (
        lambda x: _table(x) and all(_number(v) for v in x.values()),
        "a table of finite numbers",
    ),
    "intolerant_windows": (lambda x: isinstance(x, list), "a list"),
    "start": (lambda x: x is None or _table(x), "a table or null"),  # [task] start
}


def _type_name(x: Any) -> str:
    """The JSON type of a parsed value, for a message (never the value itself)."""
    names = {bool: "a boolean", int: "a number", float: "a number", str: "a string"}
    if x is None:
        return "null"
    if isinstance(x, list):
        return "a list"
    if isinstance(x, dict):
        return "a table"
    return names.get(type(x), type(x).__name__)


def check_summary(path: Path, doc: Any, steps: int) -> dict[str, Any]:
    """``summary.json`` (parsed) with every field of its type, for a task of ``steps`` steps.

    ``predicted_tolerated`` is checked where it is read, against the robot's joints.

    Raises:
        ResultFileError: Naming the first field missing or of another type
            (and its JSON type), or ``steps`` other than the task's.
    """
    if not isinstance(doc, dict):
        raise ResultFileError(path, f"must be a table, not {_type_name(doc)}")
    for field, (ok, what) in SUMMARY_FIELDS.items():
        if field not in doc:
            raise ResultFileError(path, f"[{field}] is missing (it must be {what})")
        if not ok(doc[field]):
            raise ResultFileError(path, f"[{field}] must be {what}, not {_type_name(doc[field])}")
    for field, (ok, what) in _OPTIONAL_FIELDS.items():
        if field in doc and not ok(doc[field]):
            raise ResultFileError(path, f"[{field}] must be {what}, not {_type_name(doc[field])}")
    if doc["steps"] != steps:
        raise ResultFileError(path, f"[steps] is {doc['steps']}, task.json has {steps} steps")
    if "found" in doc and doc["fault_tolerant"] != (doc["found"] and doc["certified"]):
        raise ResultFileError(
            path,
            f"[fault_tolerant] is {str(doc['fault_tolerant']).lower()}, but [found] is "
            f"{str(doc['found']).lower()} and [certified] {str(doc['certified']).lower()} "
            "(fault tolerant means found and certified)",
        )
    return doc


def found_of(doc: dict[str, Any]) -> bool:
    """Whether the plan of a checked ``summary.json`` (:func:`check_summary`) found a candidate.

    ``found`` where it is written; in a ``summary.json`` written before it
    existed, ``fault_tolerant``, which then meant a candidate found.
    """
    return bool(doc["found"] if "found" in doc else doc["fault_tolerant"])
