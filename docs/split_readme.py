"""Move README.md's sections into the docs pages; leave README.md a front page.

Run once, from the repository root, after the branches that add README sections
are merged::

    python docs/split_readme.py          # then: make docs, git diff, commit

What it does (the site it builds is the same page for page, since the pages
read exactly what the build-time hook put there):

1. every ``<!-- README: TITLE -->`` marker of a page under ``docs/`` is replaced
   by that README section, rendered as the hook renders it (headings shifted,
   links rewritten for the page's folder);
2. every README section no page includes becomes ``docs/guide/<slug>.md``, and
   its line is added to ``mkdocs.yml``'s nav above ``# guide-end``;
3. README.md keeps its intro (the text before the first ``## ``) and gets a
   ``## Documentation`` section: a picture and links to the pages.

It refuses to run (exit 2, nothing written) when a marker names no README
section or README.md has no sections left to move. ``--root DIR`` runs it on a
copy (``tests/test_docs.py`` does).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import readme_sections as rs  # noqa: E402

__all__ = ["front_page", "main", "split_readme"]

#: The picture of the front page (a figure the README already shows).
PICTURE = (
    "![Where on the table the RMMS arm draws its circle fault tolerantly]"
    "(docs/sweeps/rmms_table_map.png)"
)


def _nav_entries(mkdocs_yml: str) -> list[tuple[str, str]]:
    """(title, page) of every nav line ``- Title: page.md``, in order."""
    out = []
    for line in mkdocs_yml.splitlines():
        item = line.strip()
        if item.startswith("- ") and item.endswith(".md") and ": " in item:
            title, _, page = item[2:].rpartition(": ")
            out.append((title.strip(), page.strip()))
    return out


def front_page(intro: str, mkdocs_yml: str) -> str:
    """README.md as a front page: its intro, a picture, and links to the docs pages."""
    groups: dict[str, list[str]] = {}
    for title, page in _nav_entries(mkdocs_yml):
        part = page.split("/")[0] if "/" in page else "guide"
        if (
            page == "index.md"
            or page.startswith("reference/api/")
            and page != ("reference/api/index.md")
        ):
            continue
        title = "API" if page == "reference/api/index.md" else title
        groups.setdefault(part, []).append(f"[{title}](docs/{page})")
    names = {"tutorials": "Tutorials", "guide": "Guide", "reference": "Reference"}
    lines = [
        intro.rstrip("\n"),
        "",
        "## Documentation",
        "",
        "`make docs` builds the documentation site into `site/` (open `site/index.html`);",
        "its pages are the Markdown files under `docs/`.",
        "",
    ]
    for part, links in groups.items():
        lines.append(f"- **{names.get(part, part.title())}**: " + ", ".join(links) + ".")
    lines += ["", PICTURE, ""]
    return "\n".join(lines)


def split_readme(root: Path) -> list[str]:
    """Move the sections of ``root/README.md`` into ``root/docs``; the files written.

    Raises:
        SystemExit: A marker names no README section, or nothing is left to move.
    """
    readme_path, docs, mkdocs_path = root / "README.md", root / "docs", root / "mkdocs.yml"
    readme = readme_path.read_text(encoding="utf-8")
    intro, sections = rs.split(readme)
    movable = [s for s in sections if not any(rs.find([s], f) for f in rs.FRONT_PAGE)]
    if not movable:
        raise SystemExit("split_readme: README.md has no sections to move (already split?)")
    pages: dict[Path, str] = {}
    used: set[int] = set()
    for page in sorted(docs.rglob("*.md")):
        text = page.read_text(encoding="utf-8")
        titles = rs.markers(text)
        if not titles:
            continue
        uri = page.relative_to(docs).as_posix()
        expanded, missing = rs.expand(text, uri, readme)
        if missing:
            raise SystemExit(f"split_readme: {uri}: README.md has no section {missing[0]!r}")
        used.update(id(s) for t in titles if (s := rs.find(sections, t)) is not None)
        pages[page] = expanded
    mkdocs_yml = mkdocs_path.read_text(encoding="utf-8")
    nav_lines = []
    for section in movable:
        if id(section) in used:
            continue
        uri = f"guide/{rs.slug(section.title)}.md"
        if (docs / uri).exists() or docs / uri in pages:
            uri = uri[:-3] + "-readme.md"
        pages[docs / uri] = rs.render(section.text, uri, shift=-1)
        nav_lines.append(f"      - {section.title.replace('`', '')}: {uri}")
    if nav_lines:
        marker = "      # guide-end"
        if marker not in mkdocs_yml:
            raise SystemExit("split_readme: mkdocs.yml has no '# guide-end' line in its nav")
        mkdocs_yml = mkdocs_yml.replace(marker, "\n".join(nav_lines) + "\n" + marker, 1)
    written = []
    for page, text in pages.items():
        page.parent.mkdir(parents=True, exist_ok=True)
        page.write_text(text, encoding="utf-8")
        written.append(str(page.relative_to(root)))
    mkdocs_path.write_text(mkdocs_yml, encoding="utf-8")
    readme_path.write_text(front_page(intro, mkdocs_yml), encoding="utf-8")
    return written + ["mkdocs.yml", "README.md"]


def main(argv: list[str] | None = None) -> int:
    """Command line: ``python docs/split_readme.py [--root DIR]``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    default = Path(__file__).resolve().parent.parent
    parser.add_argument("--root", type=Path, default=default, help="the repository root")
    args = parser.parse_args(argv)
    try:
        written = split_readme(args.root)
    except SystemExit as exc:
        print(exc, file=sys.stderr)
        return 2
    print("wrote " + ", ".join(written))
    return 0


if __name__ == "__main__":
    sys.exit(main())
