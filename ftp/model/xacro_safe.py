"""Safe xacro: robot files expanded without running anything they contain.

ROS xacro evaluates every ``${...}`` with Python's ``eval`` and offers
``$(env)``, ``load_yaml`` and the ``python.`` namespace, so a robot file can
run commands and read any file. :func:`restricted_xacro` patches the
installed ``xacro`` module for the duration of one expansion so that:

- ``${...}`` goes to :func:`evaluate`, which parses the text with :mod:`ast`
  and walks a whitelist of node types itself (never ``eval``): numbers,
  strings, property names, arithmetic, comparisons, ``a if c else b``,
  ``and``/``or``/``not``, and calls of the math functions robot files use
  (:data:`SAFE_FUNCTIONS`). There is no attribute access except
  ``namespace.property`` of an included file's namespace and ``math.<name>``,
  no subscripts, no other calls; numbers are bounded
  (:data:`MAX_MAGNITUDE`, exponent checks before ``**`` runs) and so are
  strings (:data:`MAX_STRING_CHARS`) and expressions
  (:data:`MAX_EXPRESSION_CHARS`);
- the global symbols are those functions and ``pi``, ``e``, ``tau`` only:
  no ``python.``, ``xacro.``, ``load_yaml``, ``dotify``;
- ``$(...)`` allows ``$(arg name)`` and ``$(find pkg)`` for the packages the
  caller knows, nothing else (no ``$(env)``, ``$(optenv)``, ``$(cwd)``);
- every included file is checked by the caller's ``check_include`` (inside
  the robot's folder or a known package, size) before xacro opens it;
- the expansion runs within a :class:`ExpansionBudget`: elements visited, macro
  calls, macro nesting, expression nodes, characters substituted and a
  wall-time deadline, counted inside the patched functions (no signals, so
  it works in any thread).

What is refused raises :class:`XacroRefused`; xacro wraps it in its own
exception, which the loader turns into one :class:`~ftp.exceptions.RobotError`.
"""

from __future__ import annotations

import ast
import contextlib
import math
import operator
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

__all__ = [
    "MAX_EXPRESSION_CHARS",
    "MAX_MAGNITUDE",
    "MAX_STRING_CHARS",
    "SAFE_CONSTANTS",
    "SAFE_FUNCTIONS",
    "ExpansionBudget",
    "XacroRefused",
    "evaluate",
    "restricted_xacro",
    "xacro_lock",
]

MAX_EXPRESSION_CHARS = 4096
MAX_STRING_CHARS = 1 << 20  # any string an expression or a substitution yields
MAX_MAGNITUDE = 1e300  # |number| any step of an expression may produce
MAX_DEPTH = 64  # nesting of an expression's syntax tree

Value = bool | int | float | str

xacro_lock = threading.RLock()
"""Held while the ``xacro`` module is patched (or used unpatched): one expansion at a time."""


class XacroRefused(Exception):
    """A xacro construct that safe mode does not allow, or a budget exceeded."""


def _checked(value: Any) -> Value:
    """``value`` if it is a bounded number or string, else :class:`XacroRefused`."""
    if isinstance(value, bool):
        return value
    if isinstance(value, (int, float)):
        if not abs(value) <= MAX_MAGNITUDE:  # also catches nan and inf
            raise XacroRefused(f"number out of range (|x| <= {MAX_MAGNITUDE:g}): {value!r:.40}")
        return value
    if isinstance(value, str):
        if len(value) > MAX_STRING_CHARS:
            raise XacroRefused(f"string longer than {MAX_STRING_CHARS} characters")
        return value
    raise XacroRefused(f"value of type {type(value).__name__} is not allowed")


def _number(value: Any, what: str) -> float | int:
    if not isinstance(value, (int, float)):  # bool is an int, as in Python
        raise XacroRefused(f"{what} needs numbers, got {type(value).__name__}")
    return value


def _power(base: Any, exponent: Any) -> float | int:
    """``base ** exponent`` for numbers, refused before it runs when it would be huge."""
    base, exponent = _number(base, "**"), _number(exponent, "**")
    if isinstance(base, int) and isinstance(exponent, int) and exponent > 0 and abs(base) > 1:
        if exponent * math.log2(abs(base)) > 1000:  # > 2**1000 > MAX_MAGNITUDE
            raise XacroRefused(f"number out of range: {base} ** {exponent}")
    try:
        result = base**exponent
    except OverflowError:
        raise XacroRefused(f"number out of range: {base} ** {exponent}") from None
    if isinstance(result, complex):
        raise XacroRefused(f"complex result: {base} ** {exponent}")
    return result


def _concat_or_add(a: Any, b: Any) -> Any:
    if isinstance(a, str) and isinstance(b, str):
        if len(a) + len(b) > MAX_STRING_CHARS:
            raise XacroRefused(f"string longer than {MAX_STRING_CHARS} characters")
        return a + b
    return _number(a, "+") + _number(b, "+")


def _numeric(op: Callable[[Any, Any], Any], symbol: str) -> Callable[[Any, Any], Any]:
    def apply(a: Any, b: Any) -> Any:
        return op(_number(a, symbol), _number(b, symbol))

    return apply


_BINARY: dict[type[ast.operator], Callable[[Any, Any], Any]] = {
    ast.Add: _concat_or_add,
    ast.Sub: _numeric(operator.sub, "-"),
    ast.Mult: _numeric(operator.mul, "*"),
    ast.Div: _numeric(operator.truediv, "/"),
    ast.FloorDiv: _numeric(operator.floordiv, "//"),
    ast.Mod: _numeric(operator.mod, "%"),
    ast.Pow: _power,
}
_COMPARE: dict[type[ast.cmpop], Callable[[Any, Any], Any]] = {
    ast.Eq: operator.eq,
    ast.NotEq: operator.ne,
    ast.Lt: operator.lt,
    ast.LtE: operator.le,
    ast.Gt: operator.gt,
    ast.GtE: operator.ge,
}


def _real(f: Callable[..., Any]) -> Callable[..., Any]:
    """A math function that takes and returns numbers only."""

    def wrapper(*args: Any) -> Any:
        return f(*(_number(a, f.__name__) for a in args))

    wrapper.__name__ = f.__name__
    return wrapper


def _to_str(value: Any) -> str:
    return str(_checked(value))


def _to_int(value: Any, *base: int) -> int:
    if isinstance(value, str):
        return int(value, *base)
    return int(_number(value, "int"))


def _to_float(value: Any) -> float:
    if isinstance(value, str):
        return float(value)
    return float(_number(value, "float"))


def _to_bool(value: Any) -> bool:
    return bool(_checked(value))


def _min(*args: Any) -> Any:
    return min(_number(a, "min") for a in args)


def _max(*args: Any) -> Any:
    return max(_number(a, "max") for a in args)


def _round(value: Any, *digits: Any) -> Any:
    places = [int(_number(d, "round")) for d in digits]
    if any(abs(d) > 400 for d in places):  # round(5, -10**9) would build 10**(10**9)
        raise XacroRefused(f"round: digits out of range (|digits| <= 400): {places}")
    return round(_number(value, "round"), *places)


_MATH_NAMES = (
    "sin cos tan asin acos atan atan2 sinh cosh tanh asinh acosh atanh radians degrees "
    "sqrt exp log log10 log2 floor ceil fabs fmod hypot copysign trunc"
).split()

SAFE_FUNCTIONS: dict[str, Callable[..., Any]] = {
    **{name: _real(getattr(math, name)) for name in _MATH_NAMES},
    "pow": _power,
    "abs": _real(abs),
    "min": _min,
    "max": _max,
    "round": _round,
    "int": _to_int,
    "float": _to_float,
    "str": _to_str,
    "bool": _to_bool,
}
"""The functions a safe expression may call, by name (also as ``math.<name>``)."""

SAFE_CONSTANTS: dict[str, float] = {"pi": math.pi, "e": math.e, "tau": math.tau}
"""The constants a safe expression may name (also as ``math.<name>``)."""

_SAFE_BY_ID = {id(f): f for f in SAFE_FUNCTIONS.values()}


def _is_safe_function(value: Any) -> bool:
    return _SAFE_BY_ID.get(id(value)) is value


@dataclass
class ExpansionBudget:
    """Limits on one expansion, counted inside the patched xacro functions.

    Attributes:
        seconds: Wall-time budget [s] from the start of the expansion.
        elements: Most XML elements xacro may visit (over all passes).
        macro_calls: Most macro expansions.
        macro_depth: Deepest nesting of macro calls.
        nodes: Most expression syntax nodes evaluated.
        characters: Most characters substitutions may produce in all (the
            expanded document is at most about this plus the files' text).
    """

    seconds: float = 10.0
    elements: int = 200_000
    macro_calls: int = 10_000
    macro_depth: int = 50
    nodes: int = 2_000_000
    characters: int = 32 << 20
    used_characters: int = field(default=0, init=False)
    used_elements: int = field(default=0, init=False)
    used_macro_calls: int = field(default=0, init=False)
    used_nodes: int = field(default=0, init=False)
    deadline: float = field(default=math.inf, init=False)

    def start(self) -> None:
        """Start the clock."""
        self.deadline = time.monotonic() + self.seconds

    def check_time(self) -> None:
        """Raise :class:`XacroRefused` when the deadline has passed."""
        if time.monotonic() > self.deadline:
            raise XacroRefused(f"expansion took longer than {self.seconds:g} s (budget)")

    def count(self, what: str, used: int, limit: int) -> int:
        """One more ``what``; raise :class:`XacroRefused` past ``limit``."""
        used += 1
        if used > limit:
            raise XacroRefused(f"expansion exceeds {limit} {what} (budget)")
        if used % 256 == 0:
            self.check_time()
        return used


class _Evaluator:
    """Walks an expression's syntax tree over a whitelist of node types."""

    def __init__(self, lookup: Callable[[str], Any], budget: ExpansionBudget | None) -> None:
        self.lookup = lookup
        self.budget = budget

    def name(self, identifier: str) -> Any:
        if identifier.startswith("_"):
            raise XacroRefused(f"name {identifier!r} is not allowed")
        return self.lookup(identifier)

    def attribute(self, node: ast.Attribute, depth: int) -> Any:
        from xacro import NameSpace

        base = self.value_of(node.value, depth + 1, allow_namespace=True)
        if not isinstance(base, NameSpace) or node.attr.startswith("_"):
            raise XacroRefused(f"attribute access .{node.attr} is not allowed")
        try:
            return base[node.attr]
        except KeyError:
            raise XacroRefused(f"name {node.attr!r} is not defined in that namespace") from None

    def call(self, node: ast.Call, depth: int) -> Value:
        if node.keywords:
            raise XacroRefused("keyword arguments are not allowed")
        if isinstance(node.func, ast.Name):
            func = self.name(node.func.id)
        elif isinstance(node.func, ast.Attribute):
            func = self.attribute(node.func, depth)
        else:
            raise XacroRefused("only the whitelisted functions may be called")
        if not _is_safe_function(func):
            raise XacroRefused(
                f"calling {ast.unparse(node.func)!r} is not allowed "
                f"(allowed: {', '.join(sorted(SAFE_FUNCTIONS))})"
            )
        args = [self.eval(a, depth + 1) for a in node.args]
        try:
            return _checked(func(*args))
        except XacroRefused:
            raise
        except (ArithmeticError, ValueError, TypeError) as exc:
            raise XacroRefused(f"{ast.unparse(node)}: {exc}") from None

    def value_of(self, node: ast.expr, depth: int, allow_namespace: bool = False) -> Any:
        """A Name's or Attribute's raw value (a namespace where allowed)."""
        from xacro import NameSpace

        if isinstance(node, ast.Name):
            value = self.name(node.id)
        elif isinstance(node, ast.Attribute):
            value = self.attribute(node, depth)
        else:
            return self.eval(node, depth)
        if allow_namespace and isinstance(value, NameSpace):
            return value
        if _is_safe_function(value):
            raise XacroRefused(f"function {ast.unparse(node)!r} used without a call")
        return _checked(value)

    def eval(self, node: ast.expr, depth: int) -> Value:
        if depth > MAX_DEPTH:
            raise XacroRefused(f"expression nested deeper than {MAX_DEPTH}")
        if self.budget is not None:
            self.budget.used_nodes = self.budget.count(
                "expression nodes", self.budget.used_nodes, self.budget.nodes
            )
        if isinstance(node, ast.Constant):
            if isinstance(node.value, (bool, int, float, str)):
                return _checked(node.value)
            raise XacroRefused(f"constant {node.value!r} is not allowed")
        if isinstance(node, (ast.Name, ast.Attribute)):
            return self.value_of(node, depth)
        if isinstance(node, ast.BinOp):
            op = _BINARY.get(type(node.op))
            if op is None:
                raise XacroRefused(f"operator {type(node.op).__name__} is not allowed")
            left, right = self.eval(node.left, depth + 1), self.eval(node.right, depth + 1)
            try:
                return _checked(op(left, right))
            except XacroRefused:
                raise
            except (ArithmeticError, ValueError, TypeError) as exc:
                raise XacroRefused(f"{ast.unparse(node)}: {exc}") from None
        if isinstance(node, ast.UnaryOp):
            operand = self.eval(node.operand, depth + 1)
            if isinstance(node.op, ast.Not):
                return not operand
            if isinstance(node.op, ast.USub):
                return _checked(-_number(operand, "-"))
            if isinstance(node.op, ast.UAdd):
                return _checked(+_number(operand, "+"))
            raise XacroRefused(f"operator {type(node.op).__name__} is not allowed")
        if isinstance(node, ast.BoolOp):
            result = self.eval(node.values[0], depth + 1)
            for item in node.values[1:]:
                if isinstance(node.op, ast.And) and not result:
                    break
                if isinstance(node.op, ast.Or) and result:
                    break
                result = self.eval(item, depth + 1)
            return result
        if isinstance(node, ast.Compare):
            left = self.eval(node.left, depth + 1)
            for op_node, right_node in zip(node.ops, node.comparators):
                op = _COMPARE.get(type(op_node))
                if op is None:
                    raise XacroRefused(f"comparison {type(op_node).__name__} is not allowed")
                right = self.eval(right_node, depth + 1)
                try:
                    if not op(left, right):
                        return False
                except TypeError as exc:
                    raise XacroRefused(f"{ast.unparse(node)}: {exc}") from None
                left = right
            return True
        if isinstance(node, ast.IfExp):
            if self.eval(node.test, depth + 1):
                return self.eval(node.body, depth + 1)
            return self.eval(node.orelse, depth + 1)
        if isinstance(node, ast.Call):
            return self.call(node, depth)
        raise XacroRefused(f"{type(node).__name__} is not allowed in a safe expression")


def evaluate(
    expression: str, lookup: Callable[[str], Any], budget: ExpansionBudget | None = None
) -> Value:
    """Evaluate one xacro ``${...}`` expression without ``eval``.

    Args:
        expression: The text between ``${`` and ``}``.
        lookup: Value of a property name (raise ``KeyError`` or ``NameError``
            when undefined). Values may be numbers, strings, booleans, the
            functions of :data:`SAFE_FUNCTIONS` and xacro namespaces.
        budget: Counts the syntax nodes evaluated, when given.

    Returns:
        A number, string or boolean.

    Raises:
        XacroRefused: For anything outside the whitelist, a number or string
            out of range, an arithmetic error, or an undefined name.
    """
    if not isinstance(expression, str):
        raise XacroRefused(f"expression must be text, got {type(expression).__name__}")
    text = expression.strip()
    if len(text) > MAX_EXPRESSION_CHARS:
        raise XacroRefused(f"expression longer than {MAX_EXPRESSION_CHARS} characters")
    try:
        tree = ast.parse(text, mode="eval")
    except (SyntaxError, ValueError, MemoryError, RecursionError) as exc:
        raise XacroRefused(f"invalid expression {text!r}: {exc}") from None

    def checked_lookup(name: str) -> Any:
        try:
            return lookup(name)
        except (KeyError, NameError):
            raise XacroRefused(f"name {name!r} is not defined") from None

    return _Evaluator(checked_lookup, budget).eval(tree.body, 0)


def _safe_symbols() -> dict[str, Any]:
    """The global symbols of a safe expansion: whitelisted functions and constants."""
    from xacro import NameSpace

    math_ns = NameSpace()
    math_ns.update(SAFE_FUNCTIONS)
    math_ns.update(SAFE_CONSTANTS)
    return {**SAFE_FUNCTIONS, **SAFE_CONSTANTS, "math": math_ns}


#: The ``xacro`` module's functions :func:`restricted_xacro` replaces.
PATCHED = (
    "safe_eval",
    "eval_extension",
    "eval_text",
    "eval_all",
    "handle_macro_call",
    "get_include_files",
    "_global_symbols",
)


class _SafeXacro:
    """The replacements of the ``xacro`` module's functions for one safe expansion.

    Each wraps (or replaces) the function of the same name in ``originals``
    and charges what it does to the budget.
    """

    def __init__(
        self,
        packages: Mapping[str, str],
        check_include: Callable[[str], None],
        budget: ExpansionBudget,
        originals: Mapping[str, Any],
    ) -> None:
        self.packages = packages
        self.check_include = check_include
        self.budget = budget
        self.originals = originals

    def patches(self) -> dict[str, Any]:
        """Name in the ``xacro`` module -> its safe replacement."""
        return {
            "safe_eval": self.safe_eval,
            "eval_extension": self.eval_extension,
            "eval_text": self.eval_text,
            "eval_all": self.eval_all,
            "handle_macro_call": self.handle_macro_call,
            "get_include_files": self.get_include_files,
            "_global_symbols": _safe_symbols(),
        }

    def charge(self, text: str) -> str:
        """Count a piece of substituted text as it is made, before xacro joins pieces."""
        budget = self.budget
        budget.used_characters += len(text)
        if budget.used_characters > budget.characters:
            raise XacroRefused(
                f"substitutions produce more than {budget.characters} characters (budget)"
            )
        return text

    def safe_eval(self, expr: Any, symbols: Any, locals: Any = None) -> Value:
        """An expression, through the restricted evaluator (:func:`evaluate`)."""
        self.budget.check_time()
        value = evaluate(expr, symbols.__getitem__, self.budget)
        return self.charge(value) if isinstance(value, str) else value

    def eval_extension(self, text: str) -> str:
        """``$(arg name)`` and ``$(find pkg)`` of a known package; nothing else."""
        import xacro

        words = text[2:-1].split()
        if len(words) == 2 and words[0] == "arg":
            args = xacro.substitution_args_context.get("arg", {})
            if words[1] not in args:
                raise XacroRefused(f"undefined substitution argument {words[1]!r}")
            return self.charge(_checked(str(args[words[1]])))  # type: ignore[arg-type]
        if len(words) == 2 and words[0] == "find":
            if words[1] not in self.packages:
                known = ", ".join(sorted(self.packages)) or "none"
                raise XacroRefused(f"unknown package {words[1]!r} in {text} (known: {known})")
            return self.packages[words[1]]
        raise XacroRefused(f"substitution {text} is not allowed (only $(arg name) and $(find pkg))")

    def eval_text(self, text: Any, symbols: Any) -> Any:
        """Xacro's substitution of a text, its result checked and charged."""
        result = self.originals["eval_text"](text, symbols)
        if isinstance(result, str) and isinstance(text, str) and "$" in text:
            _checked(result)
            self.charge(result)
        return result

    def eval_all(self, node: Any, macros: Any, symbols: Any) -> None:
        """Xacro's processing of an element, counted."""
        budget = self.budget
        budget.used_elements = budget.count("elements", budget.used_elements, budget.elements)
        self.originals["eval_all"](node, macros, symbols)

    def handle_macro_call(self, node: Any, macros: Any, symbols: Any) -> bool:
        """Xacro's macro call, counted, its nesting bounded."""
        import xacro

        budget = self.budget
        if node.tagName.startswith("xacro:"):
            budget.used_macro_calls = budget.count(
                "macro calls", budget.used_macro_calls, budget.macro_calls
            )
            if len(xacro.macrostack or ()) >= budget.macro_depth:
                raise XacroRefused(f"macros nested deeper than {budget.macro_depth} (budget)")
        return bool(self.originals["handle_macro_call"](node, macros, symbols))

    def get_include_files(self, filename_spec: str, symbols: Any) -> Iterator[str]:
        """Xacro's included files, each checked before xacro opens it."""
        for filename in self.originals["get_include_files"](filename_spec, symbols):
            self.check_include(filename)
            yield filename


@contextlib.contextmanager
def restricted_xacro(
    packages: Mapping[str, str],
    check_include: Callable[[str], None],
    budget: ExpansionBudget | None = None,
) -> Iterator[ExpansionBudget]:
    """Patch the ``xacro`` module for one safe expansion; restore it afterwards.

    Args:
        packages: Package name -> directory, for ``$(find pkg)``.
        check_include: Called with each file name an ``xacro:include``
            resolves to (against the including file's directory), before
            xacro opens it; raises to refuse it.
        budget: The limits (defaults of :class:`ExpansionBudget` when ``None``).

    Yields:
        The budget, started.
    """
    import xacro

    budget = budget or ExpansionBudget()
    with xacro_lock:
        saved = {name: getattr(xacro, name) for name in PATCHED}
        try:
            for name, value in _SafeXacro(packages, check_include, budget, saved).patches().items():
                setattr(xacro, name, value)
            budget.start()
            yield budget
        finally:
            for name, value in saved.items():
                setattr(xacro, name, value)
