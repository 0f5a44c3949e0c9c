"""The documentation site's generators: the task-file and CLI references.

`make docs` (CI) builds the site itself with `mkdocs build --strict`; that takes
about 20 s, so the suite checks what the build is made of: the task-file
reference lists every key the parser accepts (and no other), the CLI reference
every option of every command, and the front page links to pages that exist.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
sys.path.insert(0, str(DOCS))

import reference_gen  # noqa: E402

from ftp.exceptions import TaskFileError  # noqa: E402
from ftp.model.obstacles import OBSTACLE_KINDS  # noqa: E402
from ftp.model.task_space import TASK_SPACE_KINDS  # noqa: E402
from ftp.settings import ControllerSettings, PlannerSettings  # noqa: E402
from ftp.task import parse_task  # noqa: E402


def test_probed_keys_are_the_parsers():
    keys = reference_gen.accepted_keys()
    # independent answers: the settings classes' fields, the kinds' own key lists
    assert keys["planner"] == sorted(PlannerSettings.names())
    assert keys["controller"] == sorted(ControllerSettings.names())
    for kind, cls in OBSTACLE_KINDS.items():
        assert keys[f"obstacles:{kind}"] == sorted({"kind", "name", *cls.keys})
    space_keys = {k for cls in TASK_SPACE_KINDS.values() for k in cls.keys}
    assert space_keys <= set(keys["task"])
    assert {"duration", "space", "steps"} <= set(keys["task"])
    assert set(keys) == set(reference_gen.SECTIONS) - {"robot.args"}


@pytest.mark.parametrize("table", ["", "robot", "task", "limits", "failures"])
def test_every_probed_key_parses(table):
    """Each key the reference lists is one the parser reads (it is not refused as unknown)."""
    keys = reference_gen.accepted_keys()[table]
    for key in keys:
        data = reference_gen._minimal()
        target = data if table == "" else data.setdefault(table, {})
        target.setdefault(key, "x")  # a wrong value: refused for its value, not as unknown
        try:
            parse_task(data, "t.toml", ROOT)
        except TaskFileError as exc:
            assert "unknown key" not in exc.reason, (table, key, exc)
    data = reference_gen._minimal()
    (data if table == "" else data.setdefault(table, {}))["not_a_key"] = 1
    with pytest.raises(TaskFileError, match="unknown key"):  # non-vacuity: the check can fail
        parse_task(data, "t.toml", ROOT)


def test_task_reference_documents_every_key(monkeypatch):
    assert reference_gen.undocumented() == []
    text = reference_gen.task_file_reference()
    for table, keys in reference_gen.accepted_keys().items():
        heading = reference_gen.SECTIONS[table][0]
        part = text.split(f"## {heading}\n", 1)[1].split("\n## ", 1)[0]
        for key in keys:
            assert f"| `{key}` |" in part, (table, key)
        assert "not documented yet" not in part
    # no row for a key the parser does not accept
    accepted = reference_gen.accepted_keys()
    for table, key in reference_gen.MEANINGS:
        assert key in accepted[table], (table, key)
    obstacle_keys = {k for t, keys in accepted.items() if t.startswith("obstacles:") for k in keys}
    assert set(reference_gen.OBSTACLE_MEANINGS) == obstacle_keys
    # non-vacuity: a key without a meaning is reported
    monkeypatch.delitem(reference_gen.MEANINGS, ("task", "clearance"))
    assert reference_gen.undocumented() == ["task.clearance"]


def test_settings_docs_parse_every_field():
    for cls in (PlannerSettings, ControllerSettings):
        docs = reference_gen.setting_docs(cls)
        assert sorted(docs) == sorted(cls.names())
        assert all(docs.values())
    assert "α" in reference_gen.setting_docs(ControllerSettings)["gain"]


def test_cli_reference_shows_every_option():
    from ftp.cli import COMMANDS

    options = reference_gen.cli_options()
    assert len(options) == len(COMMANDS) + 1  # ftp and each command
    assert "--no-refine" in options["ftp plan"] and "--json" in options["ftp arms"]
    text = reference_gen.cli_reference()
    for command, names in options.items():
        part = text.split(f"## `{command}`\n", 1)[1].split("\n## ", 1)[0]
        for name in names:
            assert name in part, (command, name)
    assert "--no-such-option" not in text


def test_the_front_page_links_to_pages_that_exist():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    links = [part.split(")")[0] for part in readme.split("](docs/")[1:]]
    assert len(links) > 15  # tutorials, guide, reference, the picture
    for link in links:
        assert (DOCS / link).is_file(), link
    nav = (ROOT / "mkdocs.yml").read_text(encoding="utf-8")
    pages = [p.relative_to(DOCS).as_posix() for p in DOCS.rglob("*.md")]
    assert all(page in nav for page in pages if not page.startswith("reference/api/")), pages
