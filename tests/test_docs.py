"""The documentation site's generators: README sections, task-file and CLI references.

`make docs` (CI) builds the site itself with `mkdocs build --strict`; that takes
about 20 s, so the suite checks what the build is made of: the task-file
reference lists every key the parser accepts (and no other), the CLI reference
every option of every command, the README markers name real sections, and
`docs/split_readme.py` moves the sections without changing a page.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
sys.path.insert(0, str(DOCS))

import readme_sections as rs  # noqa: E402
import reference_gen  # noqa: E402
import split_readme  # noqa: E402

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


def test_readme_split_and_render():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    intro, sections = rs.split(readme)
    assert intro + "".join(s.text for s in sections) == readme
    assert intro.startswith("# ") and len(sections) > 5
    # a "## " inside a code fence is no heading; headings and links are rewritten outside only
    text = "## A\n```sh\n## not a heading\n# comment [x](docs/a.png)\n```\n### B [x](docs/a.png)\n"
    _, parts = rs.split(text)
    assert [s.title for s in parts] == ["A"]
    out = rs.render(text, "tutorials/page.md", shift=-1)
    assert out.splitlines()[0] == "# A" and "## not a heading" in out
    assert "# comment [x](docs/a.png)" in out and "## B [x](../a.png)" in out
    assert rs.render("[t](tasks/x.toml) [u](https://x.org/a)", "p.md") == (
        "t (`tasks/x.toml`) [u](https://x.org/a)"
    )


def test_every_marker_names_a_readme_section():
    import hooks

    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    _, sections = rs.split(readme)
    included = set()
    for page in DOCS.rglob("*.md"):
        text = page.read_text(encoding="utf-8")
        _, missing = rs.expand(text, page.relative_to(DOCS).as_posix(), readme)
        assert missing == [], page
        included |= {rs.find(sections, t).title for t in rs.markers(text) if t != rs.INTRO}
    # what no page includes gets a page of its own at build time: nothing is left out
    extra = {s.title for s in hooks.unincluded(DOCS, readme)}
    assert included | extra == {s.title for s in sections} - set(rs.FRONT_PAGE)
    assert included & extra == set()
    # non-vacuity: a marker for no section is reported
    assert rs.expand("<!-- README: No such section -->", "p.md", readme)[1] == ["No such section"]


def _copy_repo(dest: Path) -> Path:
    shutil.copy(ROOT / "README.md", dest / "README.md")
    shutil.copy(ROOT / "mkdocs.yml", dest / "mkdocs.yml")
    shutil.copytree(DOCS, dest / "docs", ignore=shutil.ignore_patterns("*.py", "__pycache__"))
    return dest


def test_split_readme_keeps_every_page(tmp_path):
    root = _copy_repo(tmp_path)
    readme = (root / "README.md").read_text(encoding="utf-8")
    before = {
        p.relative_to(root / "docs").as_posix(): rs.expand(
            p.read_text(encoding="utf-8"), p.relative_to(root / "docs").as_posix(), readme
        )[0]
        for p in (root / "docs").rglob("*.md")
    }
    extra = _unincluded_pages(root, readme)
    assert split_readme.main(["--root", str(root)]) == 0
    front = (root / "README.md").read_text(encoding="utf-8")
    intro, sections = rs.split(front)
    assert [s.title for s in sections] == ["Documentation"]
    assert intro == rs.split(readme)[0]
    after = {
        p.relative_to(root / "docs").as_posix(): p.read_text(encoding="utf-8")
        for p in (root / "docs").rglob("*.md")
    }
    for uri, text in before.items():
        assert after[uri] == text, uri  # the page reads the same
        assert "<!-- README" not in after[uri]
    for uri, section in extra.items():  # sections no page included are pages now
        assert after[uri] == rs.render(section.text, uri, shift=-1)
        assert f": {uri}" in (root / "mkdocs.yml").read_text(encoding="utf-8")
    # the front page links to pages that exist
    for link in sections[0].text.split("](docs/")[1:]:
        assert (root / "docs" / link.split(")")[0]).is_file(), link
    # a second run has nothing to move: refused, nothing written
    assert split_readme.main(["--root", str(root)]) == 2
    assert (root / "README.md").read_text(encoding="utf-8") == front


def _unincluded_pages(root: Path, readme: str) -> dict[str, rs.Section]:
    import hooks

    return {f"guide/{rs.slug(s.title)}.md": s for s in hooks.unincluded(root / "docs", readme)}


def test_split_readme_adds_a_page_for_a_new_section(tmp_path):
    root = _copy_repo(tmp_path)
    readme = (root / "README.md").read_text(encoding="utf-8")
    new = "## A new feature\n\nIt does [this](docs/sweeps/rmms_table_map.png).\n"
    (root / "README.md").write_text(readme + "\n" + new, encoding="utf-8")
    assert split_readme.main(["--root", str(root)]) == 0
    page = (root / "docs/guide/a-new-feature.md").read_text(encoding="utf-8")
    assert page == "# A new feature\n\nIt does [this](../sweeps/rmms_table_map.png).\n"
    nav = (root / "mkdocs.yml").read_text(encoding="utf-8")
    assert "- A new feature: guide/a-new-feature.md\n      # guide-end" in nav
