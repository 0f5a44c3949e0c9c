"""README.md as sections, and the docs pages that include them.

The documentation site takes most of its text from README.md, split at its
``## `` headings (outside code fences). A docs page includes a section with a
marker line::

    <!-- README: Sweeps -->        the section whose title starts with "Sweeps",
                                    its "## " heading as the page's "# "
    <!-- README(2): Task files -->  the same, its heading kept at level 2
    <!-- README: (intro) -->       the text before the first "## " heading

Links are rewritten for the page's place: a README link ``docs/x.png`` is
``../x.png`` from ``docs/tutorials/sweep.md``; a relative link to a file outside
``docs/`` (which the site does not have) becomes its text and the path in code.

Both the MkDocs hook (``docs/hooks.py``, at build time) and
``docs/split_readme.py`` (once, to move the sections into the docs files) use
this module, so the site is the same before and after the move.
"""

from __future__ import annotations

import posixpath
import re
from dataclasses import dataclass

__all__ = [
    "FRONT_PAGE",
    "INTRO",
    "MARKER",
    "Section",
    "expand",
    "find",
    "markers",
    "render",
    "slug",
    "split",
]

#: A marker line: ``<!-- README: TITLE -->`` or ``<!-- README(LEVEL): TITLE -->``.
MARKER = re.compile(r"^<!-- README(?:\((?P<level>[1-6])\))?: (?P<title>.+?) -->[ \t]*$", re.M)
#: The marker title of the text before the first ``## `` heading.
INTRO = "(intro)"
#: Sections that stay in README.md as its front page and are no docs page.
FRONT_PAGE = ("Documentation",)

_FENCE = re.compile(r"^\s*(```|~~~)")
_HEADING = re.compile(r"^(#{1,6}) ")
#: A markdown link or image with a relative target: ``[text](target)``.
_LINK = re.compile(r"(?P<bang>!?)\[(?P<text>[^\]\n]*)\]\((?P<target>[^)\s]+)\)")


@dataclass(frozen=True)
class Section:
    """One ``## `` section of README.md.

    Attributes:
        title: The heading's text, without the ``## ``.
        text: The whole section, its heading line first, ending with a newline.
    """

    title: str
    text: str


def _lines_outside_fences(text: str) -> list[tuple[str, bool]]:
    """Each line of ``text`` (with its end) and whether it is outside a code fence."""
    out, fenced = [], False
    for line in text.splitlines(keepends=True):
        if _FENCE.match(line):
            fenced = not fenced
            out.append((line, False))
        else:
            out.append((line, not fenced))
    return out


def split(readme: str) -> tuple[str, list[Section]]:
    """README.md as its intro (before the first ``## ``) and its ``## `` sections."""
    intro: list[str] = []
    sections: list[tuple[str, list[str]]] = []
    for line, outside in _lines_outside_fences(readme):
        if outside and line.startswith("## "):
            sections.append((line[3:].strip(), [line]))
        elif sections:
            sections[-1][1].append(line)
        else:
            intro.append(line)
    return "".join(intro), [Section(title, "".join(lines)) for title, lines in sections]


def _norm(title: str) -> str:
    return " ".join(title.lower().split())


def find(sections: list[Section], title: str) -> Section | None:
    """The section whose title is ``title`` or starts with it (case and spaces ignored)."""
    want = _norm(title)
    exact = [s for s in sections if _norm(s.title) == want]
    if exact:
        return exact[0]
    starting = [s for s in sections if _norm(s.title).startswith(want)]
    return starting[0] if len(starting) == 1 else None


def slug(title: str) -> str:
    """A file name for a section title: lower case, words joined by ``-``."""
    words = re.findall(r"[a-z0-9]+", title.lower())
    return "-".join(words[:6]) or "section"


def _rewrite_link(match: re.Match[str], page: str) -> str:
    target = match.group("target")
    if re.match(r"^[a-z][a-z0-9+.-]*:", target) or target.startswith(("#", "/")):
        return match.group(0)  # a URL, an anchor, an absolute path
    path, _, anchor = target.partition("#")
    if path.startswith("docs/"):
        rel = posixpath.relpath(path[len("docs/") :], posixpath.dirname(page) or ".")
        rel += f"#{anchor}" if anchor else ""
        return f"{match.group('bang')}[{match.group('text')}]({rel})"
    return f"{match.group('text')} (`{path}`)"


def render(text: str, page: str, shift: int = 0) -> str:
    """README text as it reads in docs page ``page`` (its path under ``docs/``).

    Args:
        text: A section (or the intro) of README.md.
        page: The page's path relative to ``docs/``, e.g. ``"tutorials/sweep.md"``.
        shift: Levels added to every heading (``-1``: ``## `` becomes ``# ``).
    """
    out = []
    for line, outside in _lines_outside_fences(text):
        if outside:
            heading = _HEADING.match(line)
            if heading and shift:
                level = min(6, max(1, len(heading.group(1)) + shift))
                line = "#" * level + line[len(heading.group(1)) :]
            line = _LINK.sub(lambda m: _rewrite_link(m, page), line)
        out.append(line)
    return "".join(out)


def markers(page_text: str) -> list[str]:
    """The README titles a page's markers name."""
    return [m.group("title") for m in MARKER.finditer(page_text)]


def expand(page_text: str, page: str, readme: str) -> tuple[str, list[str]]:
    """A docs page with each README marker replaced by its section.

    Args:
        page_text: The page's markdown.
        page: The page's path relative to ``docs/``.
        readme: The text of README.md.

    Returns:
        The page's markdown, and the titles of its markers that name no
        section of README.md (each left as a visible note on the page).
    """
    intro, sections = split(readme)
    missing: list[str] = []

    def replace(match: re.Match[str]) -> str:
        title, level = match.group("title"), int(match.group("level") or 1)
        if title == INTRO:
            return render(intro, page).strip("\n")
        section = find(sections, title)
        if section is None:
            missing.append(title)
            return f"*(README.md has no section {title!r})*"
        return render(section.text, page, shift=level - 2).strip("\n")

    return MARKER.sub(replace, page_text), missing
