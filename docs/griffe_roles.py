"""A griffe extension: the docstrings' reST roles as Markdown for the API reference.

The modules' Google docstrings cross-reference with reST roles
(``:class:`~ftp.task.Task```, ``:math:`\\alpha```) that Markdown would print
as they are. Before mkdocstrings renders a docstring, each role becomes inline
code: the ``~`` form shows the last name only, as Sphinx does.
"""

from __future__ import annotations

import re
from typing import Any

import griffe

__all__ = ["ReSTRoles", "markdown_roles"]

_ROLE = re.compile(r":(?:py:)?(?:math|class|func|meth|mod|data|attr|exc|obj|const):`(~?)([^`]+)`")


def markdown_roles(text: str) -> str:
    """``text`` with each reST role as inline code (``~a.b.C`` as ``C``)."""

    def code(match: re.Match[str]) -> str:
        target = match.group(2)
        return f"`{target.rsplit('.', 1)[-1] if match.group(1) else target}`"

    return _ROLE.sub(code, text)


class ReSTRoles(griffe.Extension):
    """Rewrite every object's docstring with :func:`markdown_roles`."""

    def on_instance(self, *, obj: griffe.Object, **kwargs: Any) -> None:
        """Called by griffe for each object it loads."""
        if obj.docstring is not None:
            obj.docstring.value = markdown_roles(obj.docstring.value)
