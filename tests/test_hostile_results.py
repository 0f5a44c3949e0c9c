"""Hostile result directories (issue 23): no link followed, nothing removed that ftp did not write.

Every case uses real symbolic links, FIFOs and hard links on a result
directory planned once for the module (the shipped planar task, 5 steps),
each beside an ``outside`` folder whose files must stay unchanged and whose
content must never be printed:

* the lock file ``.ftp-lock`` as a link (dangling or not), a directory, a
  FIFO or a hard link: ``verify``, ``view`` and ``plan`` refuse it, exit 2,
  and write nothing through it;
* a result file as a link (to a copy of itself outside, to a secret, to a
  file inside, dangling), a FIFO or a directory: refused without reading it;
  a changed file is refused by its digest before it is parsed, and a file
  that passed its digest is quoted in at most a short excerpt;
* a manifest listing ``..``, a subdirectory or any name outside a plan's:
  refused by ``verify``, and the next ``plan`` removes nothing;
* ``summary.json`` fields of the wrong type;
* writers: a directory not written by ftp is refused, files ftp did not
  write are kept, a name that is a directory is refused before anything is
  removed, and what a killed write left (its staging directory) is cleaned
  by the next write, following no link;
* a hypothesis fuzz of all of these together through ``ftp verify``.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import re
import shutil
import signal
import stat
import subprocess
import sys
import tempfile
from collections import Counter
from collections.abc import Iterator
from pathlib import Path
from typing import Any, NamedTuple

import pytest
from conftest import ROOT, SHIPPED, run_captured, stderr_lines
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from ftp.exceptions import FtpError
from ftp.io import LOCK_NAME, STAGING_INDEX, STAGING_PREFIX, dir_lock, sha256_hex, write_files
from ftp.results import MANIFEST, check_result_dir, load_saved_plan, write_plan_files
from ftp.results.summary import SUMMARY_FIELDS

QUICK = ["--instants", "1", "--no-figures", "-q"]
# the fuzz's verification: at 50 Hz (the task's 150 Hz tracks to 6e-5 m, 50 Hz to 2e-4 m, both
# within the tolerance) a third of the control ticks; the fuzz is about the directory, not the law
FUZZ_VERIFY = ["--instants", "1", "--rate", "50", "--no-figures", "-q"]
TINY = ["--steps", "5", "--spacing", "3", "--no-certify", "--no-figures", "-q"]
SECRET = "SECRET-7f3a9c"  # in every file outside the result directory: never printed
JOINTS = "t,joint1,joint2,joint3"
PLAN_NAMES = ["manifest.json", "plan.npz", "task.json", "robot.urdf", "summary.json"]
CSV = "trajectory.csv"


@pytest.fixture(scope="module")
def base(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A result directory of the shipped planar task, planned once (5 steps, 3 degrees)."""
    out = tmp_path_factory.mktemp("hostile") / "base"
    code, _, err = run_captured(["plan", SHIPPED, *TINY, "--out", out])
    assert code == 0, err
    assert {p.name for p in out.iterdir()} == {*PLAN_NAMES, CSV}
    return out


class Tree(NamedTuple):
    """A copy of the result directory (``D``) beside files it must never touch or print."""

    root: Path
    result: Path
    outside: Path

    def snapshot(self) -> dict[str, Any]:
        """Every entry outside ``D``: its kind and content (a link's target, a file's bytes)."""
        seen: dict[str, Any] = {}
        for top, dirs, files in os.walk(self.root, followlinks=False):
            here = Path(top)
            if here == self.result:
                dirs[:] = []
                continue
            for name in [*dirs, *files]:
                path = here / name
                if path == self.result:
                    continue
                mode = os.lstat(path).st_mode
                if stat.S_ISLNK(mode):
                    seen[str(path)] = ("link", os.readlink(path))
                elif stat.S_ISREG(mode):
                    seen[str(path)] = ("file", path.read_bytes())
                else:
                    seen[str(path)] = ("other", stat.S_IFMT(mode))
        return seen


def make_tree(root: Path, base: Path) -> Tree:
    """``root/D`` (a copy of ``base``) and ``root/outside``: secrets and copies of D's files."""
    result = root / "D"
    shutil.copytree(base, result)
    outside = root / "outside"
    outside.mkdir()
    (outside / "victim.txt").write_text("data\n")
    (outside / "secret.txt").write_text(f"{SECRET} password line\nsecond {SECRET}\n")
    rows = "".join(f"{SECRET},0,0,0\n" for _ in range(5))
    (outside / "secret_cell.csv").write_text(f"{JOINTS}\n{rows}")
    (outside / "secret_header.csv").write_text(f"{SECRET}:x:0:0\n")
    (outside / "folder").mkdir()
    (outside / "folder" / "inside.txt").write_text(f"{SECRET}\n")
    for p in base.iterdir():  # copies of the result files: their digests match the manifest
        shutil.copyfile(p, outside / f"copy_{p.name}")
    return Tree(root, result, outside)


@pytest.fixture()
def tree(tmp_path: Path, base: Path) -> Tree:
    return make_tree(tmp_path, base)


def one_error(err: str) -> str:
    lines = stderr_lines(err)
    assert len(lines) == 1, err
    assert lines[0].startswith("ftp: error: ") and "Traceback" not in err
    return lines[0]


def relist(out: Path, name: str, content: bytes) -> None:
    """List ``content`` for ``name`` in ``out``'s manifest (nothing else is written)."""
    manifest = json.loads((out / MANIFEST).read_text())
    manifest["files"][name] = {"sha256": sha256_hex(content), "bytes": len(content)}
    (out / MANIFEST).write_text(json.dumps(manifest, indent=2) + "\n")


def rewrite(out: Path, name: str, content: bytes) -> None:
    """Replace the regular file ``name`` (never through a link) and list it."""
    (out / name).unlink(missing_ok=True)
    (out / name).write_bytes(content)
    relist(out, name, content)


def plan_argv(out: Path) -> list[Any]:
    return ["plan", SHIPPED, *TINY, "--out", out]


def commands(tree: Tree) -> dict[str, list[Any]]:
    return {
        "verify": ["verify", tree.result, *QUICK],
        "view": ["view", tree.result, "--html", tree.outside / "scene.html"],
        "plan": plan_argv(tree.result),
    }


# -- 1. the lock file is never followed -----------------------------------------------------


@pytest.mark.parametrize("target", ["victim.txt", "new.txt"])
@pytest.mark.parametrize("command", ["verify", "view", "plan"])
def test_a_linked_lock_file_is_refused(tree: Tree, command: str, target: str) -> None:
    lock = tree.result / LOCK_NAME
    lock.symlink_to(tree.outside / target)  # new.txt: a dangling link
    before, manifest = tree.snapshot(), (tree.result / MANIFEST).read_bytes()
    code, out, err = run_captured(commands(tree)[command])
    assert code == 2
    line = one_error(err)
    assert f"{lock}: the lock file is a symbolic link" in line
    assert tree.snapshot() == before  # victim.txt not truncated, new.txt not created
    assert (tree.outside / "victim.txt").read_text() == "data\n"
    assert not (tree.outside / "new.txt").exists()
    assert (tree.result / MANIFEST).read_bytes() == manifest and out == ""
    lock.unlink()  # non-vacuity: without the link the same command runs
    code, _, err = run_captured(commands(tree)[command])
    assert code == 0, err
    assert not lock.exists() and not lock.is_symlink()


def _fifo(path: Path) -> None:
    os.mkfifo(path)


def _directory(path: Path) -> None:
    path.mkdir()


@pytest.mark.parametrize("make", [_fifo, _directory], ids=["fifo", "directory"])
def test_a_lock_file_that_is_not_a_regular_file_is_refused(tree: Tree, make: Any) -> None:
    make(tree.result / LOCK_NAME)
    with alarm(60):
        code, _, err = run_captured(["verify", tree.result, *QUICK])
    assert code == 2
    assert f"{tree.result / LOCK_NAME}: the lock file is not a regular file" in one_error(err)


def test_a_hard_linked_lock_file_is_refused(tree: Tree) -> None:
    victim = tree.outside / "victim.txt"
    os.link(victim, tree.result / LOCK_NAME)  # the same file under two names
    code, _, err = run_captured(["verify", tree.result, *QUICK])
    assert code == 2 and "the lock file has other hard links" in one_error(err)
    assert victim.read_text() == "data\n" and victim.stat().st_nlink == 2


def test_the_lock_is_a_regular_file_of_the_directory_while_held(tmp_path: Path) -> None:
    with dir_lock(tmp_path) as out:
        info = os.lstat(out / LOCK_NAME)
        assert stat.S_ISREG(info.st_mode) and info.st_nlink == 1
        assert (out / LOCK_NAME).read_text() == f"{os.getpid()}\n"
    assert not (tmp_path / LOCK_NAME).exists()


# -- 2. result files: never through a link, digest before parsing -----------------------------


def _link(tree: Tree, name: str, target: str) -> None:
    path = tree.result / name
    path.unlink()
    if target == "copy":  # the file's own bytes outside: its digest matches the manifest
        path.symlink_to(tree.outside / f"copy_{name}")
    elif target == "inside":
        path.symlink_to("task.json" if name != "task.json" else "summary.json")
    elif target == "dangling":
        path.symlink_to(tree.outside / "nowhere")
    else:  # a secret outside, listed as it is (a hostile manifest of its own making)
        path.symlink_to(tree.outside / target)
        if name != MANIFEST:
            relist(tree.result, name, (tree.outside / target).read_bytes())


@pytest.mark.parametrize(
    "target", ["copy", "inside", "dangling", "secret_header.csv", "secret_cell.csv", "secret.txt"]
)
@pytest.mark.parametrize("name", [CSV, *PLAN_NAMES])
def test_a_linked_result_file_is_refused_unread(tree: Tree, name: str, target: str) -> None:
    _link(tree, name, target)
    before = tree.snapshot()
    code, out, err = run_captured(["verify", tree.result, *QUICK])
    assert code == 2
    line = one_error(err)
    assert f"{tree.result / name}: is a symbolic link; links in a result directory" in line
    assert SECRET not in err + out
    assert tree.snapshot() == before and not (tree.result / "verify.json").exists()


def test_an_untouched_copy_verifies(tree: Tree) -> None:
    """Non-vacuity of the refusals: the same directory, files regular, verifies."""
    code, _, err = run_captured(["verify", tree.result, *QUICK])
    assert code == 0, err
    assert load_saved_plan(tree.result).trajectory is not None


@pytest.mark.parametrize("make", [_fifo, _directory], ids=["fifo", "directory"])
@pytest.mark.parametrize("name", [CSV, "task.json", MANIFEST])
def test_a_result_file_that_is_not_regular_is_refused(tree: Tree, name: str, make: Any) -> None:
    (tree.result / name).unlink()
    make(tree.result / name)
    with alarm(60):
        code, _, err = run_captured(["verify", tree.result, *QUICK])
    assert code == 2
    kind = "a FIFO" if make is _fifo else "a directory"
    assert f"{tree.result / name}: is {kind}, not a regular file" in one_error(err)


def test_a_changed_file_is_refused_by_its_digest_before_parsing(tree: Tree) -> None:
    """A cell of a changed trajectory.csv is never quoted: the digest is checked first."""
    rows = (tree.result / CSV).read_text().splitlines()
    rows[1] = f"{SECRET}" + rows[1][rows[1].index(",") :]
    (tree.result / CSV).write_text("\n".join(rows) + "\n")  # the manifest not updated
    code, _, err = run_captured(["verify", tree.result, *QUICK])
    assert code == 2
    line = one_error(err)
    assert f"{tree.result / CSV}: changed since it was planned" in line and SECRET not in line
    # non-vacuity: listed consistently, the same cell is the parser's to refuse, quoted
    relist(tree.result, CSV, (tree.result / CSV).read_bytes())
    code, _, err = run_captured(["verify", tree.result, *QUICK])
    assert code == 2 and f"line 2, column t: '{SECRET}' is not a number" in one_error(err)


def test_a_file_that_passed_its_digest_is_quoted_in_a_short_escaped_excerpt(tree: Tree) -> None:
    header = "t," + "\x1b[31m" + "x" * 2_000  # an escape sequence and a long header
    rewrite(tree.result, CSV, (header + "\n").encode())
    code, _, err = run_captured(["verify", tree.result, *QUICK])
    assert code == 2
    line = one_error(err)
    assert "\x1b" not in line and "\\x1b[31m" in line and "..." in line
    assert len(line) < len(str(tree.result)) + 300


# -- 3. the manifest's names, summary.json's types ------------------------------------------


@pytest.mark.parametrize("entry", ["..", "sub", "a/b", "../outside/secret.txt", "notes.txt", ""])
def test_a_manifest_naming_anything_but_a_plan_file_is_refused(tree: Tree, entry: str) -> None:
    assert run_captured(["verify", tree.result, *QUICK])[0] == 0  # verify.json there now
    (tree.result / "sub").mkdir()
    (tree.result / "sub" / "keep.txt").write_text("mine\n")
    manifest = json.loads((tree.result / MANIFEST).read_text())
    manifest["files"][entry] = {"sha256": "0" * 64, "bytes": 1}
    (tree.result / MANIFEST).write_text(json.dumps(manifest))
    code, _, err = run_captured(["verify", tree.result, *QUICK])
    assert code == 2
    line = one_error(err)
    assert f"{tree.result / MANIFEST}: lists {entry!r}, not a file of a plan" in line
    # the next plan into the directory removes nothing: it is refused before that
    files = {p.name: p.read_bytes() for p in tree.result.iterdir() if p.is_file()}
    code, _, err = run_captured(plan_argv(tree.result))
    assert code == 2
    assert "holds a result whose index cannot be read" in one_error(err)
    assert {p.name: p.read_bytes() for p in tree.result.iterdir() if p.is_file()} == files
    assert (tree.result / "sub" / "keep.txt").read_text() == "mine\n"
    with pytest.raises(FtpError, match="index cannot be read"):  # the check before any work
        check_result_dir(tree.result)


def _wrong_type(value: Any) -> Any:
    """A JSON value of another type than ``value``'s."""
    if isinstance(value, bool) or value is None:
        return "true"
    if isinstance(value, (int, float)):
        return str(value)
    if isinstance(value, str):
        return 1
    if isinstance(value, list):
        return {"a": value}
    return [value]


@pytest.mark.parametrize("field", list(SUMMARY_FIELDS))
def test_every_summary_field_is_checked_for_its_type(tree: Tree, field: str) -> None:
    summary = json.loads((tree.result / "summary.json").read_text())
    summary[field] = _wrong_type(summary[field])
    rewrite(tree.result, "summary.json", json.dumps(summary).encode())
    code, _, err = run_captured(["verify", tree.result, *QUICK])
    assert code == 2
    assert f"summary.json: [{field}] must be" in one_error(err)


def test_summary_steps_as_text_or_another_count_is_refused(tree: Tree) -> None:
    summary = json.loads((tree.result / "summary.json").read_text())
    for steps, message in [
        ("5", "[steps] must be a whole number, not a string"),
        (6, "[steps] is 6, task.json has 5 steps"),
    ]:
        rewrite(tree.result, "summary.json", json.dumps({**summary, "steps": steps}).encode())
        code, _, err = run_captured(["verify", tree.result, *QUICK])
        assert code == 2 and f"summary.json: {message}" in one_error(err)
    rewrite(tree.result, "summary.json", json.dumps(summary).encode())  # non-vacuity
    assert run_captured(["verify", tree.result, *QUICK])[0] == 0


# -- 4. writers: only what ftp wrote ------------------------------------------------------


def plan_set(base: Path) -> dict[str, bytes]:
    """The file set of the base plan, in write order (manifest last), as plan_files makes it."""
    names = [CSV, "plan.npz", "task.json", "robot.urdf", "summary.json", MANIFEST]
    return {name: (base / name).read_bytes() for name in names}


def test_a_directory_ftp_did_not_write_is_refused(tree: Tree, base: Path) -> None:
    mine = tree.root / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("mine\n")
    code, _, err = run_captured(plan_argv(mine))
    assert code == 2
    assert f"{mine}: is not empty and holds no ftp result (it has 'notes.txt')" in one_error(err)
    assert [p.name for p in mine.iterdir()] == ["notes.txt"]
    with pytest.raises(FtpError, match=re.escape(f"--out {mine}: is not empty")):
        check_result_dir(mine)
    with pytest.raises(FtpError, match="holds no ftp result"):
        write_plan_files(plan_set(base), mine)
    # non-vacuity: a new, an empty and an ftp result directory are accepted
    (tree.root / "empty").mkdir()
    for ok in (tree.root / "new", tree.root / "empty", tree.result):
        assert check_result_dir(ok) == ok
    write_plan_files(plan_set(base), tree.root / "empty")
    assert run_captured(["verify", tree.root / "empty", *QUICK])[0] == 0


def test_replanning_keeps_the_files_ftp_did_not_write(tree: Tree, base: Path) -> None:
    (tree.result / "notes.txt").write_text("mine\n")
    (tree.result / "robot.srdf").write_text("<robot/>\n")  # a plan's name, listed by nobody
    code, _, err = run_captured(plan_argv(tree.result))
    assert code == 0, err
    assert (tree.result / "notes.txt").read_text() == "mine\n"
    assert (tree.result / "robot.srdf").read_text() == "<robot/>\n"


def test_a_file_ftp_did_not_write_is_not_replaced(tree: Tree, base: Path) -> None:
    manifest = json.loads((tree.result / MANIFEST).read_text())
    del manifest["files"][CSV]  # as a plan that found no trajectory writes it
    (tree.result / MANIFEST).write_text(json.dumps(manifest))
    (tree.result / CSV).write_text("my own trajectory\n")
    before = {p.name: p.read_bytes() for p in tree.result.iterdir()}
    with pytest.raises(FtpError, match=re.escape(f"{tree.result / CSV}: was not written by ftp")):
        write_plan_files(plan_set(base), tree.result)
    assert {p.name: p.read_bytes() for p in tree.result.iterdir()} == before


def test_a_directory_where_a_file_goes_is_refused_before_anything_is_removed(
    tree: Tree, base: Path
) -> None:
    assert run_captured(["verify", tree.result, *QUICK])[0] == 0
    (tree.result / "plan.npz").unlink()
    (tree.result / "plan.npz").mkdir()
    (tree.result / "plan.npz" / "keep.txt").write_text("mine\n")
    before = {p.name for p in tree.result.iterdir()}
    manifest = (tree.result / MANIFEST).read_bytes()
    with pytest.raises(FtpError, match="plan.npz: is a directory"):
        write_plan_files(plan_set(base), tree.result)
    assert {p.name for p in tree.result.iterdir()} == before
    assert (tree.result / MANIFEST).read_bytes() == manifest
    assert (tree.result / "plan.npz" / "keep.txt").read_text() == "mine\n"


def test_write_files_refuses_names_that_are_not_plain(tmp_path: Path) -> None:
    for name in ("..", "a/b", "", ".ftp-lock"):
        with pytest.raises(FtpError, match="not a file name ftp writes"):
            write_files(tmp_path, {name: b"x"})
    assert list(tmp_path.iterdir()) == []
    assert [p.name for p in write_files(tmp_path, {"ok.txt": b"x"})] == ["ok.txt"]


KILLED_WRITER = """
import os, signal, sys
from pathlib import Path
real, moved = os.replace, []
def replace_then_die(*args, **kwargs):
    real(*args, **kwargs)
    moved.append(args[0])
    if len(moved) == 2:  # two files moved in, the manifest and the rest not
        os.kill(os.getpid(), signal.SIGKILL)
os.replace = replace_then_die
from ftp.results import write_plan_files
base, out = Path(sys.argv[1]), Path(sys.argv[2])
names = ["trajectory.csv", "plan.npz", "task.json", "robot.urdf", "summary.json", "manifest.json"]
write_plan_files({n: (base / n).read_bytes() for n in names}, out)
"""


def test_what_a_killed_write_left_is_cleaned_by_the_next(tree: Tree, base: Path) -> None:
    assert run_captured(["verify", tree.result, *QUICK])[0] == 0
    proc = subprocess.run(
        [sys.executable, "-c", KILLED_WRITER, str(base), str(tree.result)],
        cwd=ROOT,
        capture_output=True,
        timeout=120,
    )
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    left = [p for p in tree.result.iterdir() if p.name.startswith(STAGING_PREFIX)]
    assert len(left) == 1 and (left[0] / STAGING_INDEX).is_file()
    assert not (tree.result / MANIFEST).exists()  # removed, its successor never moved in
    assert not (tree.result / "verify.json").exists()
    # a look-alike ftp did not make: a link to a folder outside, never followed nor removed
    (tree.result / f"{STAGING_PREFIX}link").symlink_to(tree.outside / "folder")
    before = tree.snapshot()
    code, _, err = run_captured(plan_argv(tree.result))
    assert code == 0, err
    names = {p.name for p in tree.result.iterdir()}
    assert names == {*PLAN_NAMES, CSV, f"{STAGING_PREFIX}link"}
    assert tree.snapshot() == before
    assert run_captured(["verify", tree.result, *QUICK])[0] == 0


# -- the fuzz ----------------------------------------------------------------------------

settings.register_profile(
    "hostile-ci", max_examples=2000, deadline=None, suppress_health_check=list(HealthCheck)
)
# locally 50 directories (each an ``ftp verify``, about half a second); CI 2000
settings.register_profile(
    "hostile-default", max_examples=50, deadline=None, suppress_health_check=list(HealthCheck)
)
PROFILE = settings.get_profile(
    "hostile-ci" if os.environ.get("CI") == "true" else "hostile-default"
)
OUTCOMES: Counter[str] = Counter()
FILES = [*PLAN_NAMES, CSV, "verify.json", LOCK_NAME, "robot.srdf"]
LINK_TARGETS = [
    "copy",
    "inside",
    "dangling",
    "secret.txt",
    "secret_cell.csv",
    "secret_header.csv",
    "folder",
    ".",
    "..",
    "/dev/zero",
    "/dev/null",
]
JSON_VALUES = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(2**70), 2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=20),
    st.just(SECRET),
    st.just(".."),
    st.lists(st.integers(-3, 10**6), max_size=6),
    st.just({}),
    st.just([[[[[[[[1]]]]]]]]),
)

OPERATION = st.one_of(
    st.tuples(st.just("swap"), st.sampled_from(FILES), st.sampled_from(FILES)),
    st.tuples(st.just("truncate"), st.sampled_from(FILES), st.floats(0, 1)),
    st.tuples(st.just("bytes"), st.sampled_from(FILES), st.binary(max_size=512)),
    st.tuples(st.just("flip"), st.sampled_from(FILES), st.floats(0, 1)),
    st.tuples(st.just("link"), st.sampled_from(FILES), st.sampled_from(LINK_TARGETS)),
    st.tuples(st.just("retype"), st.sampled_from(FILES), st.sampled_from(["dir", "fifo"])),
    st.tuples(
        st.just("json"),
        st.sampled_from(["task.json", "summary.json", MANIFEST]),
        st.tuples(st.integers(0, 10**6), JSON_VALUES),
    ),
    st.tuples(
        st.just("entry"),
        st.sampled_from(["..", "sub", "a/b", "../outside/secret.txt", "notes.txt", "verify.json"]),
        st.booleans(),
    ),
)


def _regular(path: Path) -> bool:
    return stat.S_ISREG(os.lstat(path).st_mode) if os.path.lexists(path) else False


def _json_paths(value: Any, prefix: tuple[Any, ...] = ()) -> Iterator[tuple[Any, ...]]:
    if isinstance(value, dict):
        for k, v in value.items():
            yield (*prefix, k)
            yield from _json_paths(v, (*prefix, k))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield (*prefix, i)
            yield from _json_paths(v, (*prefix, i))


def _remove(path: Path) -> None:
    if os.path.lexists(path):
        if stat.S_ISDIR(os.lstat(path).st_mode):
            shutil.rmtree(path)
        else:
            path.unlink()


def _apply(tree: Tree, op: tuple[Any, ...]) -> None:
    """One mutation of the result directory (a no-op where it does not apply)."""
    kind, name, arg = op
    path = tree.result / name
    if kind == "swap":
        other = tree.result / arg
        if _regular(path) and _regular(other):
            a, b = path.read_bytes(), other.read_bytes()
            path.write_bytes(b)
            other.write_bytes(a)
    elif kind in ("truncate", "flip") and _regular(path):
        data = bytearray(path.read_bytes())
        if data:
            at = min(int(arg * len(data)), len(data) - 1)
            if kind == "truncate":
                del data[at:]
            else:
                data[at] ^= 0x5A
            path.write_bytes(bytes(data))
    elif kind == "bytes":
        _remove(path)
        path.write_bytes(arg)
    elif kind == "link":
        _remove(path)
        if arg == "copy":
            path.symlink_to(tree.outside / f"copy_{name}")
        elif arg == "inside":
            path.symlink_to("task.json")
        elif arg == "dangling":
            path.symlink_to(tree.outside / "nowhere")
        elif arg.startswith("/") or arg in (".", ".."):
            path.symlink_to(arg)
        else:
            path.symlink_to(tree.outside / arg)
    elif kind == "retype":
        _remove(path)
        if arg == "dir":
            path.mkdir()
            (path / "keep.txt").write_text("x")
        else:
            os.mkfifo(path)
    elif kind == "json" and _regular(path):
        index, value = arg
        try:
            doc = json.loads(path.read_bytes())
        except ValueError:
            return
        paths = list(_json_paths(doc))
        if paths:
            at = paths[index % len(paths)]
            parent = doc
            for key in at[:-1]:
                parent = parent[key]
            parent[at[-1]] = value
            path.write_text(json.dumps(doc))
    elif kind == "entry" and _regular(tree.result / MANIFEST):
        try:
            doc = json.loads((tree.result / MANIFEST).read_bytes())
            doc["files"][name] = {"sha256": "0" * 64, "bytes": 1}
        except (ValueError, TypeError, KeyError):
            return
        if arg:
            (tree.result / "sub").mkdir(exist_ok=True)
        (tree.result / MANIFEST).write_text(json.dumps(doc))


def _relist_all(tree: Tree) -> None:
    """Make the manifest match every regular file it lists (what a careful forger does)."""
    path = tree.result / MANIFEST
    if not _regular(path):
        return
    try:
        doc = json.loads(path.read_bytes())
        listed = doc["files"]
        for name in list(listed):
            target = tree.result / name
            if isinstance(name, str) and "/" not in name and name and _regular(target):
                content = target.read_bytes()
                listed[name] = {"sha256": sha256_hex(content), "bytes": len(content)}
    except (ValueError, TypeError, KeyError, AttributeError, OSError):
        return
    path.write_text(json.dumps(doc))


class Hang(Exception):
    """``ftp verify`` ran past its time."""


@contextlib.contextmanager
def alarm(seconds: int) -> Iterator[None]:
    def ring(signum: int, frame: Any) -> None:
        raise Hang(f"still running after {seconds} s")

    previous = signal.signal(signal.SIGALRM, ring)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


RAW_OS_ERRORS = tuple(f"ftp: error: {os.strerror(n)}" for n in errno.errorcode)


def _classify(code: int, out: str, err: str) -> str:
    """The outcome's class; asserts the outcome is one ``ftp verify`` may have."""
    assert "Traceback" not in err, err
    if code == 2:
        line = one_error(err)
        assert not line.startswith(RAW_OS_ERRORS), line  # an OSError nobody named
        reason = line.split(": ", 3)[-1]
        for key in (
            "symbolic link",
            "not a regular file",
            "changed since it was planned",
            "lock file",
            "not a file of a plan",
            "not listed in",
            "missing",
            "more than the",
            "not JSON",
            "nested deeper",
            "must be",
            "member",
            "header",
            "rows, the plan has",
            "line ",
            "format is",
            "files must map",
            "is a directory",
            "not UTF-8",
            "not an .npz",
            "URDF",
            "[",
        ):
            if key in reason:
                return f"exit 2: {key}"
        return f"exit 2: other ({reason[:60]})"
    assert code in (0, 4), (code, err)  # a result: all tolerated, or not
    return f"exit {code}"


@settings(PROFILE)
@given(operations=st.lists(OPERATION, min_size=1, max_size=3), consistent=st.booleans())
def test_fuzz_verify_on_a_hostile_directory(
    base: Path, operations: list[tuple[Any, ...]], consistent: bool
) -> None:
    root = Path(tempfile.mkdtemp(prefix="ftp-hostile-"))
    try:
        tree = make_tree(root, base)
        for op in operations:
            _apply(tree, op)
        if consistent:
            _relist_all(tree)
        before = tree.snapshot()
        with alarm(120):
            code, out, err = run_captured(["verify", tree.result, *FUZZ_VERIFY])
        outcome = _classify(code, out, err)
        assert SECRET not in out + err, err
        assert tree.snapshot() == before  # nothing written outside the directory
        OUTCOMES[outcome] += 1
        event(outcome)
    finally:
        shutil.rmtree(root, ignore_errors=True)


def teardown_module() -> None:
    """Print the fuzz outcomes by class (run with ``-s`` to see them)."""
    print("\nhostile result directory fuzz outcomes:", dict(sorted(OUTCOMES.items())))
