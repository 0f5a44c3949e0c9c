"""Typed reading of a TOML table that names the dotted field of every problem.

Also the two checks made of a TOML file before and after the parser sees it,
so that reading one costs time linear in its size: :func:`long_dotted_key`
(Python's TOML parser takes time quadratic in the parts of a dotted key) and
:func:`nesting_depth`.

:class:`TableReader` is how task files (:mod:`ftp.task`) and the task-file
tables of task spaces and obstacles are read: each accessor checks a value's
type, size and range and raises :class:`~ftp.exceptions.TaskFileError` naming
the file and the dotted field (``obstacles[2].radius``), with the valid
choices where there are some.
"""

from __future__ import annotations

import re
from typing import Any

import numpy as np

from .exceptions import TaskFileError

__all__ = [
    "LIMIT",
    "MAX_KEY_PARTS",
    "MAX_MAGNITUDE",
    "MAX_STRING",
    "SHOWN",
    "TableReader",
    "long_dotted_key",
    "nesting_depth",
    "shown",
]


#: Largest magnitude of any number of a task file (coordinates [m], durations
#: [s], angles [deg]): beyond it squares overflow and the task means nothing.
MAX_MAGNITUDE = 1e9
LIMIT = "1e9"  # MAX_MAGNITUDE as messages say it


#: Longest string of a task file (names, file paths, frames) [characters].
MAX_STRING = 4096
#: Longest value shown in a message [characters].
SHOWN = 80


def shown(value: Any) -> str:
    """A value for a message: its repr, cut to ``SHOWN`` characters."""
    text = repr(value)
    return text if len(text) <= SHOWN else text[: SHOWN - 3] + "..."


def _value_at(value: Any, index: tuple[int, ...]) -> Any:
    """The element of nested lists at ``index``."""
    for i in index:
        value = value[i]
    return value


def _numeric_array(value: Any, depth: int) -> bool:
    """Whether ``value`` is nested lists ``depth`` deep of numbers (not booleans).

    Checked before numpy sees the value, so that strings, booleans, tables
    and ragged or too deep nesting are refused with one clear message.
    """
    if depth == 0:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    return isinstance(value, list) and all(_numeric_array(v, depth - 1) for v in value)


class TableReader:
    """Typed access to a TOML table that reports the dotted field on error."""

    def __init__(self, file: str | None, table: dict[str, Any], prefix: str) -> None:
        self.file, self.table, self.prefix = file, table, prefix

    def _field(self, key: str) -> str:
        return f"{self.prefix}.{key}" if self.prefix else key

    def error(self, key: str, reason: str, choices: Any = None) -> TaskFileError:
        """The error of field ``key``: its dotted name, the reason and the valid choices."""
        return TaskFileError(self.file, self._field(key), reason, choices)

    def has(self, key: str) -> bool:
        """Whether the table has ``key``."""
        return key in self.table

    def get(self, key: str, default: Any = ...) -> Any:
        """The value of ``key``, or ``default`` (required when not given)."""
        if key not in self.table:
            if default is ...:
                raise self.error(key, "missing required key")
            return default
        return self.table[key]

    def number(self, key: str, default: Any = ..., positive: bool = False) -> float:
        """A finite number of magnitude at most :data:`MAX_MAGNITUDE` (positive if asked)."""
        value = self.get(key, default)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error(key, f"must be a number, got {shown(value)}")
        if not abs(value) <= MAX_MAGNITUDE:  # NaN and inf too; exact for huge integers
            reason = f"must be a finite number of magnitude at most {LIMIT}"
            raise self.error(key, f"{reason}, got {shown(value)}")
        if positive and value <= 0:
            raise self.error(key, f"must be positive, got {value!r}")
        return float(value)

    def integer(self, key: str, default: Any = ..., minimum: int = 1) -> int:
        """An integer of at least ``minimum``."""
        value = self.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(key, f"must be an integer, got {shown(value)}")
        if value < minimum:
            raise self.error(key, f"must be at least {minimum}, got {value}")
        return int(value)

    def string(self, key: str, default: Any = ..., choices: Any = None) -> str:
        """A short string without control characters, one of ``choices`` when given."""
        value = self.get(key, default)
        if not isinstance(value, str):
            raise self.error(key, f"must be a string, got {shown(value)}", choices)
        if choices is not None and value not in choices:
            raise self.error(key, f"unknown value {shown(value)}", choices)
        if len(value) > MAX_STRING or any(ord(c) < 32 or c == "\x7f" for c in value):
            raise self.error(
                key,
                f"must be at most {MAX_STRING} characters without control characters, "
                f"got {shown(value)}",
            )
        return value

    def boolean(self, key: str, default: Any = ...) -> bool:
        """True or false."""
        value = self.get(key, default)
        if not isinstance(value, bool):
            raise self.error(key, f"must be true or false, got {value!r}")
        return value

    def array(self, key: str, shape: tuple[int | None, ...], default: Any = ...) -> np.ndarray:
        """An array of finite numbers of ``shape`` (``None``: any length)."""
        value = self.get(key, default)
        text = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
        if not _numeric_array(value, len(shape)):
            raise self.error(key, f"must be an array of numbers of shape {text}")
        try:
            arr = np.asarray(value, dtype=float)
        except (OverflowError, ValueError):  # an integer beyond float range; ragged rows
            reason = f"must have shape {text}: rows of equal length, numbers at most {LIMIT}"
            raise self.error(key, reason) from None
        ok = arr.ndim == len(shape) and all(
            want is None or want == got for want, got in zip(shape, arr.shape)
        )
        if not ok:
            raise self.error(key, f"must have shape {text}, got {arr.shape}")
        bad = ~(np.isfinite(arr) & (np.abs(arr) <= MAX_MAGNITUDE))
        if bad.any():
            where = tuple(int(i) for i in np.argwhere(bad)[0])
            raise self.error(
                key,
                f"must contain finite numbers of magnitude at most {LIMIT}, "
                f"got {shown(_value_at(value, where))} at index {list(where)}",
            )
        return arr

    def subtable(self, key: str, required: bool = True) -> TableReader:
        """The reader of the table at ``key`` (an empty one when optional and missing)."""
        value = self.get(key, ... if required else {})
        if not isinstance(value, dict):
            raise self.error(key, "must be a table")
        return TableReader(self.file, value, self._field(key))

    def reject_unknown(self, allowed: Any) -> None:
        """Refuse any key not in ``allowed``, listing them."""
        for key in self.table:
            if key not in allowed:
                raise self.error(key, "unknown key", sorted(allowed))


#: Most parts of a bare dotted key anywhere in the file (checked before parsing).
MAX_KEY_PARTS = 64


#: Where a string or a comment starts, and the rest of a one-line basic string.
_QUOTE_OR_COMMENT = re.compile(r"[\"'#]")


_BASIC_REST = re.compile(r'(?:[^"\\\n]|\\.)*"')


#: A run of the characters a dotted key is made of once its strings are blanked.
_KEY_RUN = re.compile(r"[A-Za-z0-9_\-. \t]+")


def _blank_strings(text: str) -> str:
    """``text`` with every string as ``s`` and every comment dropped, in linear time."""
    out: list[str] = []
    i = 0
    while (found := _QUOTE_OR_COMMENT.search(text, i)) is not None:
        j = found.start()
        out.append(text[i:j])
        char = text[j]
        if char == "#":
            end = text.find("\n", j)
        elif text.startswith(char * 3, j):
            end = text.find(char * 3, j + 3)
            end = -1 if end < 0 else end + 3
        elif char == '"':
            rest = _BASIC_REST.match(text, j + 1)
            end = -1 if rest is None else rest.end()
        else:
            end = text.find("'", j + 1)
            end = -1 if end < 0 else end + 1
        if end < 0:  # unterminated: the TOML parser says where
            return "".join(out)
        out.append("" if char == "#" else "s")
        i = end
    out.append(text[i:])
    return "".join(out)


def long_dotted_key(text: str) -> bool:
    """Whether a dotted key or table header of ``text`` has over :data:`MAX_KEY_PARTS` parts."""
    if text.count(".") < MAX_KEY_PARTS:
        return False
    for run in _KEY_RUN.findall(_blank_strings(text)):
        if run.count(".") >= MAX_KEY_PARTS:
            if sum(1 for part in run.split(".") if part.strip()) > MAX_KEY_PARTS:
                return True
    return False


def nesting_depth(value: Any, limit: int) -> int:
    """Nesting depth of tables and arrays (a scalar is 0, ``[]`` is 1), without recursion.

    Counting stops once the depth exceeds ``limit`` (the value returned is
    then ``limit + 1``), so a hostile value costs no more than the check needs.
    """
    deepest = 0
    stack: list[tuple[Any, int]] = [(value, 1)]
    while stack:
        item, level = stack.pop()
        if isinstance(item, (dict, list)):
            deepest = max(deepest, level)
            if deepest > limit:
                break
            children = item.values() if isinstance(item, dict) else item
            stack.extend((child, level + 1) for child in children)
    return deepest
