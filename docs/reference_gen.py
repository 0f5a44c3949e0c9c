"""The task-file and command-line references, generated from the code.

The task-file keys are not listed here by hand: :func:`accepted_keys` asks
the parser itself (:func:`ftp.task.parse_task`), table by table, for the keys
it accepts, by adding an unknown key to a minimal valid task and reading the
valid choices from the refusal. The meanings come from :data:`MEANINGS` and,
for ``[planner]`` and ``[controller]``, from the settings classes' docstrings
and defaults. A key the parser accepts that has no meaning here is listed by
:func:`undocumented` (the docs build warns, so ``make docs`` fails, and
``tests/test_docs.py`` fails).

The command-line reference is every command's ``--help``, as
:func:`ftp.cli.build_parser` formats it.
"""

from __future__ import annotations

import argparse
import dataclasses
import io
import os
import re
from contextlib import redirect_stdout
from pathlib import Path
from typing import Any

__all__ = [
    "MEANINGS",
    "OBSTACLE_MEANINGS",
    "SECTIONS",
    "accepted_keys",
    "cli_options",
    "cli_reference",
    "setting_docs",
    "task_file_reference",
    "undocumented",
]

ROOT = Path(__file__).resolve().parent.parent
#: A robot file that exists (the parser checks the file, never loads it).
_URDF = str(ROOT / "robots" / "planar3r.urdf")
_PROBE = "__docs_probe__"

#: Each table of a task file: (its heading in the reference, what it is).
SECTIONS: dict[str, tuple[str, str]] = {
    "": ("Top level", "Keys outside any table."),
    "robot": ("`[robot]`", "Where the arm comes from: exactly one of `urdf`, `xacro`, `model`."),
    "robot.args": (
        "`[robot.args]`",
        "Values of a xacro file's `<xacro:arg>` directives (only with `xacro = ...`): "
        "each key must be an argument the file declares; strings, numbers or booleans.",
    ),
    "task": (
        "`[task]`",
        "The task space, the path's timing and the clearance; the space's own keys "
        "apply only to that space.",
    ),
    "path:polyline": ('`[path]` with `kind = "polyline"`', "A polyline through points."),
    "path:circle": ('`[path]` with `kind = "circle"`', "A circle, possibly several turns."),
    "obstacles:sphere": ('`[[obstacles]]` with `kind = "sphere"`', "A ball."),
    "obstacles:cylinder": ('`[[obstacles]]` with `kind = "cylinder"`', "A solid cylinder."),
    "obstacles:box": ('`[[obstacles]]` with `kind = "box"`', "An axis-aligned box."),
    "obstacles:halfspace": (
        '`[[obstacles]]` with `kind = "halfspace"`',
        "Everything on one side of a plane (a table).",
    ),
    "limits": ("`[limits]`", "Optional: overrides the robot file's joint limits [deg]."),
    "planner": ("`[planner]`", "Optional: the planner's settings (`ftp.PlannerSettings`)."),
    "controller": (
        "`[controller]`",
        "Optional: the eq. (8) executor's settings (`ftp.ControllerSettings`).",
    ),
    "failures": ("`[failures]`", "Optional: how often each joint fails (the best effort)."),
}

#: (table, key) -> (type, default, meaning), for every table but the settings'.
MEANINGS: dict[tuple[str, str], tuple[str, str, str]] = {
    ("", "name"): ("string", "the file's stem", "The task's name (messages, tables)."),
    ("", "robot"): ("table", "required", "The arm: `[robot]`."),
    ("", "task"): ("table", "required", "The task space and timing: `[task]`."),
    ("", "path"): ("table", "required", "The Cartesian path: `[path]`."),
    ("", "obstacles"): (
        "array of tables",
        "none",
        "The obstacles: `[[obstacles]]`, at most 1000.",
    ),
    ("", "limits"): ("table", "the robot's", "Joint-limit override: `[limits]`."),
    ("", "planner"): ("table", "defaults", "Planner settings: `[planner]`."),
    ("", "controller"): ("table", "defaults", "Executor settings: `[controller]`."),
    ("", "failures"): ("table", "equal rates", "Failure rates: `[failures]`."),
    ("robot", "urdf"): ("string", "—", "A URDF file, relative to the task file."),
    ("robot", "xacro"): ("string", "—", "A xacro file, relative to the task file."),
    ("robot", "model"): (
        "string",
        "—",
        "An example-robot-data arm by name (`ftp arms` lists them).",
    ),
    ("robot", "tip"): ("string", "required", "The tip frame the path is prescribed for."),
    ("robot", "trusted"): (
        "boolean",
        "`false`",
        "Full ROS xacro, files anywhere, no size limits: only for your own robot files.",
    ),
    ("robot", "package_dirs"): (
        "array of strings",
        "`[]`",
        "Package directories (`package://X/...` is `DIR/X/...`), relative to the task file.",
    ),
    ("robot", "srdf"): (
        "string",
        "the model's, else computed",
        "An SRDF file whose `disable_collisions` pairs are left out of the self-collision "
        "pairs, relative to the task file.",
    ),
    ("robot", "args"): ("table", "`{}`", "A xacro file's arguments: `[robot.args]`."),
    ("task", "space"): (
        "string",
        "required",
        "`xy`, `xyz`, `axis` or `pose`: which part of the tip pose the path prescribes.",
    ),
    ("task", "duration"): (
        'number > 0 or "shortest"',
        "required",
        'The path\'s duration [s], constant speed; `"shortest"`: the first duration from the'
        " velocity and acceleration limits' T* at which the planned trajectory keeps them (see"
        " the export tutorial).",
    ),
    ("task", "steps"): ("integer ≥ 3", "200", "Path samples P (planner steps)."),
    ("task", "start"): (
        "array (n) [deg]",
        "none",
        "Where the arm starts: a posture on the path's first point (within the position"
        " tolerance); the trajectory begins in its region of A at step 0, or the task is refused.",
    ),
    ("task", "clearance"): (
        "number ≥ 0",
        "0",
        "Smallest distance between a link and an obstacle [m].",
    ),
    ("task", "tool_axis"): (
        "array (3)",
        "`[0, 0, 1]`",
        '`space = "axis"`: the tool axis in the tip frame (normalised; not zero).',
    ),
    ("task", "direction"): (
        "array (3)",
        "`[0, 0, -1]`",
        '`space = "axis"`: the world direction the tool axis must point to.',
    ),
    ("task", "rpy_deg"): (
        "array (3)",
        "`[0, 0, 0]`",
        '`space = "pose"`: the tool orientation, roll, pitch, yaw about fixed x, y, z [deg].',
    ),
    ("path:polyline", "kind"): ("string", "required", '`"polyline"` or `"circle"`.'),
    ("path:polyline", "points"): (
        "array (N, m)",
        "required",
        "At least two points [m], of the space's position dimension (2 for `xy`, else 3).",
    ),
    ("path:polyline", "closed"): ("boolean", "`false`", "Return to the first point."),
    ("path:circle", "kind"): ("string", "required", '`"polyline"` or `"circle"`.'),
    ("path:circle", "center"): ("array (m)", "required", "The centre [m]."),
    ("path:circle", "radius"): ("number > 0", "required", "The radius [m]."),
    ("path:circle", "normal"): (
        "array (3)",
        "`[0, 0, 1]`",
        "The circle plane's normal (not zero); the sense of travel is right-handed about it.",
    ),
    ("path:circle", "start"): (
        "array (m)",
        "centre + radius · x",
        "A point whose projection onto the circle is the start (not on the axis).",
    ),
    ("path:circle", "turns"): ("number > 0", "1", "How many times the circle is followed."),
    ("limits", "lower"): (
        "array (n)",
        "the URDF's",
        "Lower joint limits [deg], one per joint (given with `upper`).",
    ),
    ("limits", "upper"): (
        "array (n)",
        "the URDF's",
        "Upper joint limits [deg], each above its lower limit (given with `lower`).",
    ),
    ("limits", "velocity_deg_s"): (
        "number > 0 or array (n)",
        "the URDF's `<limit velocity>`",
        "Joint velocity limits [deg/s], one for all joints or one per joint; checked on the"
        " nominal run and after every failure (the `velocity` event).",
    ),
    ("limits", "acceleration_deg_s2"): (
        "number > 0 or array (n)",
        "none (a URDF gives no acceleration limit)",
        "Joint acceleration limits [deg/s^2], one for all joints or one per joint; checked on"
        " the nominal run and after every failure (the `acceleration` event), the tick at which"
        " a joint locks excepted (its velocity step is reported apart).",
    ),
    ("failures", "rate"): (
        "array (n)",
        "equal",
        "Each joint's failure rate, in model order; only the ratios count; the best effort "
        "weighs failures by it.",
    ),
}

_OBSTACLE_COMMON = {
    "kind": ("string", "required", "`sphere`, `cylinder`, `box` or `halfspace`."),
    "name": ("string", "`KIND_INDEX`", "A name for messages and the viewer."),
}
_OBSTACLE_KEYS = {
    "center": ("array (3)", "required", "The centre [m] (a cylinder's: of its axis segment)."),
    "radius": ("number > 0", "required", "The radius [m]."),
    "axis": ("array (3)", "required", "The cylinder's axis direction (not zero)."),
    "length": ("number > 0", "required", "The length of the cylinder's axis segment [m]."),
    "size": ("array (3)", "required", "The box's edge lengths along x, y, z [m]."),
    "point": ("array (3)", "required", "A point of the plane [m]."),
    "normal": (
        "array (3)",
        "required",
        "The plane's normal (not zero); the solid is on the side opposite the normal.",
    ),
}
#: Every obstacle kind's keys (a kind accepts ``kind``, ``name`` and its own).
OBSTACLE_MEANINGS = {**_OBSTACLE_COMMON, **_OBSTACLE_KEYS}


def _minimal() -> dict[str, Any]:
    """A valid task table (parsing only: the robot is never built)."""
    return {
        "robot": {"urdf": _URDF, "tip": "tip"},
        "task": {"space": "xy", "duration": 1.0},
        "path": {"kind": "polyline", "points": [[1.0, 0.0], [1.5, 0.0]]},
    }


def _probe(edit: Any, field: str) -> list[str]:
    """The keys the parser accepts where ``edit`` put the probe key (at ``field``)."""
    from ftp.exceptions import TaskFileError
    from ftp.task import parse_task

    data = _minimal()
    edit(data)
    try:
        parse_task(data, "probe.toml", ROOT)
    except TaskFileError as exc:
        if exc.field == field and exc.choices is not None:
            return sorted(str(c) for c in exc.choices)
        raise RuntimeError(f"probing [{field}]: unexpected refusal: {exc}") from None
    raise RuntimeError(f"probing [{field}]: the parser accepted an unknown key")


def accepted_keys() -> dict[str, list[str]]:
    """Every key the task parser accepts, by table (the keys of :data:`SECTIONS`).

    ``robot.args`` is left out: its keys are the xacro file's own arguments.
    """
    from ftp.model.obstacles import OBSTACLE_KINDS

    def into(table: str, extra: dict[str, Any] | None = None) -> Any:
        def edit(data: dict[str, Any]) -> None:
            data.setdefault(table, {}).update({**(extra or {}), _PROBE: 1})

        return edit

    keys = {
        "": _probe(lambda d: d.update({_PROBE: 1}), _PROBE),
        "robot": _probe(into("robot"), f"robot.{_PROBE}"),
        "task": _probe(into("task"), f"task.{_PROBE}"),
        "path:polyline": _probe(into("path"), f"path.{_PROBE}"),
        "path:circle": _probe(
            lambda d: d.update(
                path={"kind": "circle", "center": [1.0, 0.0], "radius": 0.1, _PROBE: 1}
            ),
            f"path.{_PROBE}",
        ),
        "limits": _probe(into("limits"), f"limits.{_PROBE}"),
        "planner": _probe(into("planner"), f"planner.{_PROBE}"),
        "controller": _probe(into("controller"), f"controller.{_PROBE}"),
        "failures": _probe(into("failures"), f"failures.{_PROBE}"),
    }
    for kind in OBSTACLE_KINDS:
        keys[f"obstacles:{kind}"] = _probe(
            lambda d, k=kind: d.update(obstacles=[{"kind": k, _PROBE: 1}]),
            f"obstacles[0].{_PROBE}",
        )
    return keys


def setting_docs(cls: type) -> dict[str, str]:
    """The ``Attributes:`` section of a settings class's Google docstring, by name."""
    doc = (cls.__doc__ or "").expandtabs()
    lines = doc.splitlines()
    out: dict[str, str] = {}
    inside, name, indent = False, "", 0
    for line in lines:
        if line.strip() == "Attributes:":
            inside, indent = True, len(line) - len(line.lstrip())
            continue
        if not inside:
            continue
        if line.strip() and len(line) - len(line.lstrip()) <= indent:
            break
        entry = re.match(r"^\s+(\w+): (.*)$", line)
        if entry and len(line) - len(line.lstrip()) == indent + 4:
            name = entry.group(1)
            out[name] = entry.group(2).strip()
        elif name and line.strip():
            out[name] += " " + line.strip()
    return {k: _plain(v) for k, v in out.items()}


def _plain(text: str) -> str:
    """A docstring's reST roles and double back-quotes as markdown code."""
    text = re.sub(r":(?:math|class|func|meth|mod|data|attr):`~?([^`]*)`", r"`\1`", text)
    for name, letter in (("alpha", "α"), ("beta", "β"), ("sigma", "σ"), ("theta", "θ")):
        text = text.replace(f"\\{name}", letter)
    return text.replace("``", "`")


def _settings_rows(cls: type) -> dict[str, tuple[str, str, str]]:
    docs = setting_docs(cls)
    rows = {}
    for f in dataclasses.fields(cls):
        kind = {"float": "number > 0", "int": "integer", "str": "string"}.get(str(f.type), "")
        rows[f.name] = (kind, f"`{f.default!r}`", docs.get(f.name, ""))
    return rows


def _meaning(table: str, key: str) -> tuple[str, str, str] | None:
    from ftp.settings import ControllerSettings, PlannerSettings

    if table in ("planner", "controller"):
        cls = PlannerSettings if table == "planner" else ControllerSettings
        row = _settings_rows(cls).get(key)
        return row if row and row[2] else None
    if table.startswith("obstacles:"):
        return OBSTACLE_MEANINGS.get(key)
    return MEANINGS.get((table, key))


def _order(table: str, key: str) -> tuple[int, str]:
    """A key's place in its table: the order of :data:`MEANINGS` or of the settings' fields."""
    from ftp.settings import ControllerSettings, PlannerSettings

    if table in ("planner", "controller"):
        cls = PlannerSettings if table == "planner" else ControllerSettings
        order = [f.name for f in dataclasses.fields(cls)]
    elif table.startswith("obstacles:"):
        order = list(OBSTACLE_MEANINGS)
    else:
        order = [k for t, k in MEANINGS if t == table]
    return (order.index(key) if key in order else len(order), key)


def undocumented() -> list[str]:
    """Keys the parser accepts that the reference has no meaning for (``table.key``)."""
    return [
        f"{table or '(top level)'}.{key}"
        for table, keys in accepted_keys().items()
        for key in keys
        if _meaning(table, key) is None
    ]


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def task_file_reference() -> str:
    """The markdown tables of every task-file key, one per table of the file."""
    keys = accepted_keys()
    out = []
    for table, (heading, what) in SECTIONS.items():
        out.append(f"## {heading}\n\n{what}\n")
        if table == "robot.args":
            continue
        out.append("| key | type | default | meaning |\n| --- | --- | --- | --- |")
        for key in sorted(keys[table], key=lambda k: _order(table, k)):
            kind, default, meaning = _meaning(table, key) or ("", "", "**not documented yet**")
            out.append(f"| `{key}` | {_cell(kind)} | {_cell(default)} | {_cell(meaning)} |")
        out.append("")
    return "\n".join(out)


def _parsers() -> list[tuple[str, argparse.ArgumentParser]]:
    """``ftp`` and each command's parser, in ``ftp --help``'s order."""
    from ftp.cli import build_parser

    parser = build_parser()
    out = [("ftp", parser)]
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            out.extend((f"ftp {name}", sub) for name, sub in action.choices.items())
    return out


def cli_options() -> dict[str, list[str]]:
    """Every command's option strings and positional names (what the reference must show)."""
    out = {}
    for name, parser in _parsers():
        names = []
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                names.extend(action.choices)
            elif action.option_strings:
                names.extend(action.option_strings)
            else:
                names.append(str(action.metavar or action.dest))
        out[name] = names
    return out


def _help(parser: argparse.ArgumentParser) -> str:
    """A parser's ``--help`` at 100 columns, whatever the terminal."""
    saved = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = "100"
    try:
        stream = io.StringIO()
        with redirect_stdout(stream):
            parser.print_help()
        return stream.getvalue()
    finally:
        if saved is None:
            del os.environ["COLUMNS"]
        else:
            os.environ["COLUMNS"] = saved


def cli_reference() -> str:
    """Every command's ``--help``, one section each."""
    out = []
    for name, parser in _parsers():
        text = _help(parser).rstrip()
        out.append(f"## `{name}`\n\n```text\n{text}\n```\n")
    return "\n".join(out)
