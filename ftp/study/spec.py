"""Sweep files: a template task, fixed fields and varied fields; the grid of points.

A sweep file is TOML::

    task = "../tasks/rmms_circle.toml"   # the template, relative to the sweep file
    [set]                                 # optional: fields fixed at every point
    "task.steps" = 40
    "planner.spacing_deg" = 1.0
    [[vary]]                              # one or more; the grid is their product
    field = "path.center.0"               # a dotted key into the task file;
    linspace = [0.75, 0.95, 4]            # integers index arrays
    [[vary]]
    field = "path.center.1"
    values = [0.3, 0.4, 0.5]
    [[mark]]                              # optional: points drawn on the map
    label = "the paper's centre"
    at = [0.8581, 0.4239]                 # one value per varied field

Every point is a complete task document, parsed and validated by
:func:`ftp.task.parse_task` when the grid is built (:meth:`Sweep.points`), so
that a bad grid is refused before any work. Every problem raises
:class:`~ftp.exceptions.TaskFileError` naming the sweep file and the field.

A sweep file may be hostile: a field has at most :data:`MAX_FIELD_PARTS`
parts and :data:`MAX_FIELD_CHARS` characters, a value nests at most
:data:`MAX_VALUE_DEPTH` levels, and a bare dotted key of more than
:data:`MAX_KEY_PARTS` parts is refused before the TOML parser sees it (it
takes quadratic time in them), so that reading one costs time linear in
its size.
"""

from __future__ import annotations

import copy
import itertools
import math
import sys
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..exceptions import FtpError, ResultFileError, TaskFileError
from ..tables import MAX_KEY_PARTS, long_dotted_key, nesting_depth
from ..task import MAX_FILE_BYTES, Task, load_task, parse_task
from .store import read_regular

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = [
    "Axis",
    "MAX_FIELD_CHARS",
    "MAX_FIELD_PARTS",
    "MAX_KEY_PARTS",
    "MAX_POINTS",
    "MAX_VALUE_DEPTH",
    "Mark",
    "Sweep",
    "SweepPoint",
    "load_sweep",
    "parse_sweep",
]

#: Most points a sweep may have (a typo in ``linspace`` should not queue a million plans).
MAX_POINTS = 10_000
#: Most parts of a dotted field (a task file nests a few levels: ``obstacles.0.center.0``).
MAX_FIELD_PARTS = 16
#: Longest dotted field [characters].
MAX_FIELD_CHARS = 256
#: Deepest nesting of arrays and tables in a value of ``[set]`` or ``values``.
MAX_VALUE_DEPTH = 16
#: Longest excerpt of a value or a field quoted in a message [characters].
_MAX_SHOWN = 60
_TOP_KEYS = ("task", "set", "vary", "mark")
_MARK_KEYS = ("label", "at")
#: Longest label of a mark [characters].
MAX_LABEL = 80
_VARY_KEYS = ("field", "values", "linspace")


def _parts(name: str) -> tuple[str | int, ...]:
    """A dotted field as keys and array indices: ``"a.0.b"`` -> ``("a", 0, "b")``."""
    return tuple(int(p) if p.isascii() and p.isdigit() else p for p in name.split("."))


def _shown(value: Any) -> str:
    """``repr(value)``, cut to :data:`_MAX_SHOWN` characters, for a message."""
    text = repr(value)
    return text if len(text) <= _MAX_SHOWN else text[:_MAX_SHOWN] + "..."


@dataclass(frozen=True)
class Axis:
    """One varied field and its values.

    Attributes:
        field: The dotted key into the task file, e.g. ``"path.center.0"``.
        values: The values it takes, in order (at least one).
    """

    field: str
    values: tuple[Any, ...]

    def __post_init__(self) -> None:
        if not self.values:
            raise ValueError(f"axis {self.field!r} has no values")

    @property
    def numeric(self) -> bool:
        """Whether every value is a number (a heat-map or bar-chart axis)."""
        return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in self.values)

    @property
    def planar(self) -> bool:
        """Whether every value is a vector of 2 or 3 numbers (a placement on the table)."""
        return all(
            isinstance(v, list)
            and len(v) in (2, 3)
            and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)
            for v in self.values
        )


@dataclass(frozen=True)
class SweepPoint:
    """One point of the grid: a complete, validated task.

    Attributes:
        id: The point's name in the table and its result directory, e.g. ``"p007"``.
        values: ``(field, value)`` for each varied field, in the sweep file's order.
        task: The task at this point (plain data, picklable).
    """

    id: str
    values: tuple[tuple[str, Any], ...]
    task: Task = field(repr=False)


@dataclass(frozen=True)
class Mark:
    """A point of interest drawn on the map (``[[mark]]``).

    Attributes:
        label: What it is, e.g. "the paper's centre".
        at: Its coordinates: one value per varied field, or (x, y) for one
            varied placement.
    """

    label: str
    at: tuple[float, ...]


@dataclass(frozen=True)
class Sweep:
    """A parsed sweep file.

    Attributes:
        file: The sweep file (for messages).
        task_file: The template task file, absolute.
        template: The template task's table (the parsed TOML).
        fixed: ``(field, value)`` set at every point (``[set]``).
        axes: The varied fields; the grid is the product of their values.
        marks: Points of interest drawn on the map.
    """

    file: str
    task_file: str
    template: dict[str, Any] = field(repr=False)
    fixed: tuple[tuple[str, Any], ...]
    axes: tuple[Axis, ...]
    marks: tuple[Mark, ...] = ()

    def __post_init__(self) -> None:
        if not self.axes:
            raise TaskFileError(self.file, "vary", "no [[vary]] table: the grid is empty")
        seen: set[str] = {name for name, _ in self.fixed}
        for i, axis in enumerate(self.axes):
            if axis.field in seen:
                raise TaskFileError(
                    self.file, f"vary.{i}.field", f"{axis.field!r} is set or varied twice"
                )
            seen.add(axis.field)
        if self.size > MAX_POINTS:
            raise TaskFileError(
                self.file, "vary", f"the grid has {self.size} points (at most {MAX_POINTS})"
            )

    @property
    def size(self) -> int:
        """Number of points of the grid."""
        return math.prod(len(a.values) for a in self.axes)

    @property
    def fields(self) -> list[str]:
        """The varied fields, in order."""
        return [a.field for a in self.axes]

    def document(self, values: Sequence[tuple[str, Any]]) -> dict[str, Any]:
        """The task document with the fixed fields and ``values`` written in.

        Raises:
            TaskFileError: If a field does not lead into the task (naming it).
        """
        doc = copy.deepcopy(self.template)
        for where, (name, value) in self._located(values):
            _assign(doc, name, copy.deepcopy(value), self.file, where)
        return doc

    def _located(self, values: Sequence[tuple[str, Any]]) -> list[tuple[str, tuple[str, Any]]]:
        index = {a.field: i for i, a in enumerate(self.axes)}
        fixed = [(f"set.{name}", (name, v)) for name, v in self.fixed]
        return fixed + [(f"vary.{index[n]}.field", (n, v)) for n, v in values]

    def points(self) -> list[SweepPoint]:
        """Every point of the grid, each task parsed and validated.

        Raises:
            TaskFileError: Naming the sweep file, the field and the point,
                when a field does not lead into the task or a value makes
                the task invalid.
        """
        base = Path(self.task_file).parent
        points = []
        combos = itertools.product(*(a.values for a in self.axes))
        for k, combo in enumerate(combos):
            values = tuple(zip(self.fields, combo))
            doc = self.document(values)
            point_id = f"p{k:0{max(3, len(str(self.size - 1)))}d}"
            try:
                task = parse_task(doc, self.task_file, base)
            except TaskFileError as exc:
                raise self._blame(exc, point_id, values) from None
            points.append(SweepPoint(point_id, values, task))
        seen: dict[str, str] = {}
        for point in points:  # two equal points would be one result, recorded once
            text = repr(sorted(point.task.document.items())) if point.task.document else ""
            if text in seen:
                raise TaskFileError(
                    self.file,
                    "vary",
                    f"points {seen[text]} and {point.id} are the same task (a value repeated)",
                )
            seen[text] = point.id
        return points

    def robot_error(self, exc: FtpError, point: SweepPoint) -> TaskFileError:
        """A point's robot error (its xacro does not expand, say) as the sweep file's.

        Names the ``[set]`` or ``[[vary]]`` field of the robot's table
        (``robot.args.link3_length``), or ``task`` when no field changes the
        template's robot.
        """
        return self._blame(exc, point.id, point.values, "robot", "task")

    def _blame(
        self,
        exc: FtpError,
        point_id: str,
        values: tuple[tuple[str, Any], ...],
        bad: str | None = None,
        fallback: str = "vary",
    ) -> TaskFileError:
        """A point's task error as the sweep file's, naming the field responsible."""
        if bad is None:
            field = exc.field if isinstance(exc, TaskFileError) else ""
            bad = field.replace("[", ".").replace("]", "")
        where = next(
            (
                w
                for w, (name, _) in self._located(values)
                if bad == name or bad.startswith(name + ".") or name.startswith(bad + ".")
            ),
            fallback,
        )
        shown = ", ".join(f"{n} = {_shown(v)}" for n, v in values)
        return TaskFileError(self.file, where, f"makes point {point_id} ({shown}) invalid: {exc}")


def _assign(doc: dict[str, Any], name: str, value: Any, file: str, where: str) -> None:
    """Write ``value`` at the dotted field ``name`` of ``doc`` (missing tables are created)."""
    parts = _parts(name)
    node: Any = doc
    for depth, part in enumerate(parts):
        last = depth == len(parts) - 1
        if not isinstance(node, (dict, list)) or isinstance(node, dict) == isinstance(part, int):
            reached = ".".join(str(p) for p in parts[:depth]) or "the task"  # only to fail
        else:
            reached = ""
        if isinstance(node, dict):
            if isinstance(part, int):
                raise TaskFileError(
                    file, where, f"{name!r}: {reached} is a table, not an array (no index {part})"
                )
            if last:
                node[part] = value
            else:
                node = node.setdefault(part, {})
        elif isinstance(node, list):
            if not isinstance(part, int):
                raise TaskFileError(
                    file, where, f"{name!r}: {reached} is an array; index it with an integer"
                )
            if part >= len(node):
                reached = ".".join(str(p) for p in parts[:depth]) or "the task"
                raise TaskFileError(
                    file,
                    where,
                    f"{name!r}: index {part} is out of range ({reached} has {len(node)} entries)",
                )
            if last:
                node[part] = value
            else:
                node = node[part]
        else:
            raise TaskFileError(
                file, where, f"{name!r}: {reached} is a value, not a table or an array"
            )


def _field_name(value: Any, file: str, where: str) -> str:
    """A dotted field, checked: non-empty parts, at most so many parts and characters."""
    if isinstance(value, str) and len(value) > MAX_FIELD_CHARS:
        raise TaskFileError(
            file, where, f"{_shown(value)}: longer than {MAX_FIELD_CHARS} characters"
        )
    if not isinstance(value, str) or not value or any(not p for p in value.split(".")):
        raise TaskFileError(file, where, f"must be a dotted key into the task, got {_shown(value)}")
    if value.count(".") >= MAX_FIELD_PARTS:
        raise TaskFileError(
            file, where, f"{_shown(value)}: more than {MAX_FIELD_PARTS} dotted parts"
        )
    return value


def _set_where(name: str) -> str:
    """``set.<field>``, the field cut short when it is too long to be one."""
    return f"set.{name}" if len(name) <= MAX_FIELD_CHARS else f"set.{name[:_MAX_SHOWN]}..."


def _value(value: Any, file: str, where: str) -> Any:
    """A value of ``[set]`` or ``values``, its nesting checked (it is copied into every point)."""
    if nesting_depth(value, MAX_VALUE_DEPTH) > MAX_VALUE_DEPTH:
        raise TaskFileError(file, where, f"nests arrays or tables deeper than {MAX_VALUE_DEPTH}")
    return value


def _flatten(table: dict[str, Any], file: str) -> list[tuple[str, Any]]:
    """``[set]``'s leaves as ``(dotted field, value)`` (nested tables and quoted dotted keys).

    In the file's order, without recursion, and no deeper than a field may
    be (:data:`MAX_FIELD_PARTS`).
    """
    out: list[tuple[str, Any]] = []
    stack: list[tuple[str, Iterator[tuple[str, Any]]]] = [("", iter(table.items()))]
    while stack:
        prefix, items = stack[-1]
        for key, value in items:
            name = f"{prefix}.{key}" if prefix else key
            if not isinstance(value, dict):
                out.append((name, value))
                continue
            if len(stack) >= MAX_FIELD_PARTS:
                raise TaskFileError(
                    file, _set_where(name), f"more than {MAX_FIELD_PARTS} dotted parts"
                )
            stack.append((name, iter(value.items())))
            break
        else:
            stack.pop()
    return out


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _entry(item: Any, file: str, where: str, keys: tuple[str, ...]) -> dict[str, Any]:
    """One table of an array of tables (``[[vary]]``, ``[[mark]]``), its keys checked."""
    if not isinstance(item, dict):
        raise TaskFileError(file, where, f"must be a table ([[{where.split('.')[0]}]])")
    for key in item:
        if key not in keys:
            raise TaskFileError(file, f"{where}.{key}", "unknown key", keys)
    return item


def _axis(item: Any, i: int, file: str) -> Axis:
    where = f"vary.{i}"
    item = _entry(item, file, where, _VARY_KEYS)
    if "field" not in item:
        raise TaskFileError(file, f"{where}.field", "missing required key")
    name = _field_name(item["field"], file, f"{where}.field")
    given = [k for k in ("values", "linspace") if k in item]
    if len(given) != 1:
        reason = "give exactly one of values and linspace" if given else "missing values"
        raise TaskFileError(file, f"{where}.values", f"{name!r}: {reason}", ("values", "linspace"))
    if given[0] == "values":
        values = item["values"]
        if not isinstance(values, list) or not values:
            raise TaskFileError(
                file, f"{where}.values", f"{name!r}: must be a non-empty array, got {values!r}"
            )
        where = f"{where}.values"
        return Axis(name, tuple(_value(v, file, f"{where}.{k}") for k, v in enumerate(values)))
    spec = item["linspace"]
    if not (
        isinstance(spec, list)
        and len(spec) == 3
        and _number(spec[0])
        and _number(spec[1])
        and isinstance(spec[2], int)
        and not isinstance(spec[2], bool)
        and spec[2] >= 1
    ):
        raise TaskFileError(
            file,
            f"{where}.linspace",
            f"{name!r}: must be [start, stop, num] with finite numbers and an integer "
            f"num >= 1, got {spec!r}",
        )
    start, stop, num = float(spec[0]), float(spec[1]), int(spec[2])
    if num > MAX_POINTS:
        raise TaskFileError(file, f"{where}.linspace", f"{name!r}: num {num} > {MAX_POINTS}")
    step = (stop - start) / (num - 1) if num > 1 else 0.0
    return Axis(name, tuple(round(start + k * step, 12) for k in range(num)))


def _mark(item: Any, i: int, file: str, axes: tuple[Axis, ...]) -> Mark:
    """One ``[[mark]]``: a label and one coordinate per numeric axis (or x, y of a placement)."""
    where = f"mark.{i}"
    item = _entry(item, file, where, _MARK_KEYS)
    label = item.get("label")
    if not isinstance(label, str) or not label.isprintable() or not 0 < len(label) <= MAX_LABEL:
        raise TaskFileError(
            file, f"{where}.label", f"must be a printable string of 1-{MAX_LABEL} characters"
        )
    if all(axis.numeric for axis in axes) and len(axes) <= 2:
        wanted = len(axes)
    elif len(axes) == 1 and axes[0].planar:
        wanted = 2
    else:
        raise TaskFileError(
            file, where, "marks are drawn only over one or two numeric fields or one placement"
        )
    at = item.get("at")
    if not (isinstance(at, list) and len(at) == wanted and all(_number(v) for v in at)):
        raise TaskFileError(
            file, f"{where}.at", f"must be {wanted} finite number(s): one per varied field"
        )
    return Mark(label, tuple(float(v) for v in at))


def parse_sweep(data: dict[str, Any], file: str, base: Path) -> Sweep:
    """Validate a sweep given as a dictionary (the parsed TOML).

    Args:
        data: The sweep table.
        file: The sweep file's name, for messages.
        base: Directory the template task's path is relative to.

    Raises:
        TaskFileError: Naming the sweep file and the field.
    """
    for key in data:
        if key not in _TOP_KEYS:
            raise TaskFileError(file, key, "unknown key", _TOP_KEYS)
    if not isinstance(data.get("task"), str):
        raise TaskFileError(file, "task", 'missing the template task file (task = "path.toml")')
    try:
        task_path = (base / data["task"]).resolve()
        found = task_path.is_file()
        size = task_path.stat().st_size if found else 0
    except (OSError, ValueError) as exc:  # a NUL character, a name too long
        reason = getattr(exc, "strerror", None) or exc
        raise TaskFileError(
            file, "task", f"not a usable path: {_shown(data['task'])} ({reason})"
        ) from None
    if not found:
        raise TaskFileError(file, "task", f"task file not found: {task_path}")
    if size > MAX_FILE_BYTES:
        raise TaskFileError(file, "task", f"{task_path}: larger than {MAX_FILE_BYTES >> 20} MiB")
    load_task(task_path)  # the template itself must be a valid task (its own errors name it)
    with task_path.open("rb") as stream:
        template = tomllib.load(stream)
    fixed_table = data.get("set", {})
    if not isinstance(fixed_table, dict):
        raise TaskFileError(file, "set", "must be a table of fields fixed at every point")
    fixed = tuple(
        (_field_name(n, file, _set_where(n)), _value(v, file, _set_where(n)))
        for n, v in _flatten(fixed_table, file)
    )
    raw = data.get("vary", [])
    if not isinstance(raw, list):
        raise TaskFileError(file, "vary", "must be an array of tables ([[vary]])")
    axes = tuple(_axis(item, i, file) for i, item in enumerate(raw))
    raw_marks = data.get("mark", [])
    if not isinstance(raw_marks, list):
        raise TaskFileError(file, "mark", "must be an array of tables ([[mark]])")
    marks = tuple(_mark(item, i, file, axes) for i, item in enumerate(raw_marks))
    return Sweep(file, str(task_path), template, fixed, axes, marks)


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file (the grid is built by :meth:`Sweep.points`).

    Raises:
        TaskFileError: If the file is missing or not TOML, or any field is
            wrong; the message names the sweep file and the field.
    """
    path = Path(path)
    name = str(path)
    try:
        if path.is_dir() or not path.exists():  # a FIFO or a device: refused as it is read
            what = "a directory, not a sweep file" if path.is_dir() else "sweep file not found"
            raise TaskFileError(name, "file", what)
        if path.stat().st_size > MAX_FILE_BYTES:
            raise TaskFileError(name, "file", f"larger than {MAX_FILE_BYTES >> 20} MiB")
        raw = read_regular(path, MAX_FILE_BYTES, follow=True)  # a FIFO cannot hang it
    except (OSError, ValueError) as exc:  # a name too long, a NUL character
        reason = getattr(exc, "strerror", None) or exc
        raise TaskFileError(name, "file", f"cannot be read: {reason}") from None
    except ResultFileError as exc:  # not a regular file, or grown since
        raise TaskFileError(name, "file", exc.reason) from None
    try:
        text = raw.decode("utf-8")
        if long_dotted_key(text):  # the TOML parser's time is quadratic in them
            raise TaskFileError(name, "file", f"a dotted key of more than {MAX_KEY_PARTS} parts")
        data = tomllib.loads(text)
    except RecursionError:
        raise TaskFileError(name, "file", "arrays or tables nested too deeply to parse") from None
    except tomllib.TOMLDecodeError as exc:
        raise TaskFileError(name, "file", f"not valid TOML: {exc}") from None
    except UnicodeDecodeError as exc:
        raise TaskFileError(name, "file", f"not UTF-8 text: {exc.reason}") from None
    return parse_sweep(data, name, path.parent)
