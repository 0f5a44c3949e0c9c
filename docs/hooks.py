"""MkDocs hooks: README.md's sections as pages, and the generated references.

- A page's ``<!-- README: TITLE -->`` markers are replaced by README.md's
  sections (``docs/readme_sections.py``); a marker that names no section is a
  warning, so ``mkdocs build --strict`` fails.
- A README section that no page includes (one added since the docs pages were
  written) becomes a page of its own, ``guide/<slug>.md``, at the end of the
  "Guide" part of the navigation, so nothing of the README is missing.
- ``<!-- GENERATED: task-file -->`` and ``<!-- GENERATED: cli -->`` are the
  task-file and command-line references (``docs/reference_gen.py``); a key
  the task parser accepts and the reference does not describe is a warning.
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import readme_sections  # noqa: E402
import reference_gen  # noqa: E402

log = logging.getLogger("mkdocs.hooks.ftp")

ROOT = Path(__file__).resolve().parent.parent
GENERATED = {
    "<!-- GENERATED: task-file -->": reference_gen.task_file_reference,
    "<!-- GENERATED: cli -->": reference_gen.cli_reference,
}
#: The navigation part unincluded README sections are appended to.
GUIDE = "Guide"


def _readme() -> str:
    return (ROOT / "README.md").read_text(encoding="utf-8")


def unincluded(docs_dir: Path, readme: str) -> list[readme_sections.Section]:
    """README sections that no docs page's marker names (front-page sections aside)."""
    _, sections = readme_sections.split(readme)
    named = {
        id(section)
        for page in docs_dir.rglob("*.md")
        for title in readme_sections.markers(page.read_text(encoding="utf-8"))
        if (section := readme_sections.find(sections, title)) is not None
    }
    return [
        s
        for s in sections
        if id(s) not in named
        and not any(readme_sections.find([s], f) for f in readme_sections.FRONT_PAGE)
    ]


def on_files(files: Any, config: Any) -> Any:
    """Add a page for each README section that no page includes, and put it in the nav."""
    from mkdocs.structure.files import File

    extra = unincluded(Path(config["docs_dir"]), _readme())
    nav = config["nav"]
    guide = next((item for item in nav if isinstance(item, dict) and GUIDE in item), None)
    if guide is None and extra:
        guide = {GUIDE: []}
        nav.append(guide)
    for section in extra:
        uri = f"guide/{readme_sections.slug(section.title)}.md"
        if files.get_file_from_path(uri) is not None:
            uri = uri[:-3] + "-readme.md"
        text = f"<!-- README: {section.title} -->\n"
        files.append(File.generated(config, uri, content=text))
        guide[GUIDE].append({section.title.replace("`", ""): uri})
        log.info("README section %r has no docs page yet: generated %s", section.title, uri)
    return files


def on_page_markdown(markdown: str, page: Any, config: Any, files: Any) -> str:
    """Replace the README markers and the generated references of a page."""
    markdown, missing = readme_sections.expand(markdown, page.file.src_uri, _readme())
    for title in missing:
        log.warning("%s: README.md has no section %r", page.file.src_uri, title)
    for marker, generate in GENERATED.items():
        if marker in markdown:
            markdown = markdown.replace(marker, generate())
            if marker.endswith("task-file -->"):
                for key in reference_gen.undocumented():
                    log.warning("task-file key %s is accepted but not documented", key)
    return markdown
