"""``--out`` (and ``--html``) are checked before any work: refused at once, nothing written.

A destination that cannot take the result (a file, a symbolic link, a
parent that is a file or not writable) must fail in about no time with one
``ftp: error:`` line naming the option, not after minutes of planning.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import pytest
from conftest import SHIPPED, TASKS, run_captured, stderr_lines

import ftp.pipeline
from ftp.io import check_out_dir, check_out_file

SLOW_TASK = TASKS / "rmms_circle.toml"  # several seconds to plan and certify


def _file(tmp: Path) -> Path:
    (tmp / "taken").write_text("a file\n")
    return tmp / "taken"


def _dangling(tmp: Path) -> Path:
    (tmp / "dangling").symlink_to(tmp / "nowhere")
    return tmp / "dangling"


def _link_to_dir(tmp: Path) -> Path:
    (tmp / "elsewhere").mkdir()
    (tmp / "link").symlink_to(tmp / "elsewhere")
    return tmp / "link"


def _under_a_file(tmp: Path) -> Path:
    return _file(tmp) / "sub" / "out"


CASES: list[tuple[Callable[[Path], Path], str]] = [
    (_file, "exists and is not a directory"),
    (_dangling, "is a dangling symbolic link"),
    (_link_to_dir, "is a symbolic link"),
    (_under_a_file, "is not a directory"),
]


def _tree(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*")}


def one_error(err: str) -> str:
    lines = stderr_lines(err)
    assert len(lines) == 1, err
    assert lines[0].startswith("ftp: error:") and "Traceback" not in err
    return lines[0]


@pytest.mark.parametrize(("make", "reason"), CASES, ids=[c[0].__name__ for c in CASES])
@pytest.mark.parametrize("command", ["plan", "batch", "compare"])
def test_a_bad_out_is_refused_before_planning(
    tmp_path: Path,
    make: Callable[[Path], Path],
    reason: str,
    command: str,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    out = make(tmp_path)
    before = _tree(tmp_path)
    argv = {
        "plan": ["plan", SLOW_TASK, "--out", out, "-q"],
        "batch": ["batch", str(SLOW_TASK), "--out", out, "-q"],
        "compare": ["compare", SLOW_TASK, "--out", out, "-q"],
    }[command]
    built: list[object] = []
    real_build = ftp.pipeline.build_problem

    def counted_build(*args: object, **kwargs: object) -> object:
        built.append(args)
        return real_build(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(ftp.pipeline, "build_problem", counted_build)
    code, stdout, err = run_captured(argv)
    assert code == 2
    line = one_error(err)
    assert line.startswith(f"ftp: error: --out {out}: ") and reason in line
    assert built == []  # refused before the robot was built, not after planning
    assert stdout == ""
    assert _tree(tmp_path) == before  # nothing written, nothing followed
    if out.is_symlink() and out.exists():
        assert not any(out.iterdir())


def test_a_new_or_existing_directory_is_accepted(tmp_path: Path) -> None:
    # non-vacuity: the checks accept what ftp can write
    assert check_out_dir(tmp_path) == tmp_path
    assert check_out_dir(tmp_path / "new" / "deeper") == tmp_path / "new" / "deeper"
    assert not (tmp_path / "new").exists()  # checking writes nothing
    out = tmp_path / "plan"
    code, _, err = run_captured(
        ["plan", SHIPPED, "--out", out, "--steps", "30", "--spacing", "2", "--no-figures", "-q"]
    )
    assert code in (0, 3), err
    assert (out / "manifest.json").is_file()


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write any directory")
def test_a_directory_that_is_not_writable_is_refused(tmp_path: Path) -> None:
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    try:
        code, _, err = run_captured(["plan", SLOW_TASK, "--out", locked / "out", "-q"])
        assert code == 2 and f"{locked} is not writable" in one_error(err)
        code, _, err = run_captured(["plan", SLOW_TASK, "--out", locked, "-q"])
        assert code == 2 and "the directory is not writable" in one_error(err)
    finally:
        locked.chmod(0o755)


def test_html_destination_is_checked_first(tmp_path: Path) -> None:
    assert check_out_file(tmp_path / "scene.html", "--html") == tmp_path / "scene.html"
    code, _, err = run_captured(["view", tmp_path / "no-plan", "--html", tmp_path])
    assert code == 2 and f"--html {tmp_path}: is a directory" in one_error(err)
    code, _, err = run_captured(["view", tmp_path / "no-plan", "--html", _dangling(tmp_path)])
    assert code == 2 and "--html" in one_error(err) and "dangling symbolic link" in err
