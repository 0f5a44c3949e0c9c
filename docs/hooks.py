"""MkDocs hook: the generated references.

``<!-- GENERATED: task-file -->`` and ``<!-- GENERATED: cli -->`` are the
task-file and command-line references (``docs/reference_gen.py``); a key the
task parser accepts and the reference does not describe is a warning, so
``mkdocs build --strict`` fails.
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import reference_gen  # noqa: E402

log = logging.getLogger("mkdocs.hooks.ftp")

GENERATED = {
    "<!-- GENERATED: task-file -->": reference_gen.task_file_reference,
    "<!-- GENERATED: cli -->": reference_gen.cli_reference,
}


def on_page_markdown(markdown: str, page: Any, config: Any, files: Any) -> str:
    """Replace the generated references' markers of a page."""
    for marker, generate in GENERATED.items():
        if marker in markdown:
            markdown = markdown.replace(marker, generate())
            if marker.endswith("task-file -->"):
                for key in reference_gen.undocumented():
                    log.warning("task-file key %s is accepted but not documented", key)
    return markdown
