"""Hostile sweep inputs: result directories, resume state, Dask peers, sweep files.

Each test builds the hostile input for real (symbolic links, FIFOs, a TCP
peer that never answers or answers garbage, 100k-part dotted keys) and
checks that ``ftp`` refuses it with one ``FtpError`` line, in bounded time,
touching nothing it did not write; the fuzz at the end mutates the shipped
sweeps. ~100 fuzz examples by default, 2,000 with ``CI=true``.
"""

from __future__ import annotations

import json
import os
import socket
import threading
import time
from collections import Counter
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import tomllib
from conftest import (
    ROOT,
    SHIPPED,
    SMALL_PLANAR_SET,
    TASKS,
    document_copy,
    document_paths,
    document_toml,
    run_captured,
    stderr_lines,
    sweep_file,
)
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

import ftp
from ftp.exceptions import FtpError, ResultFileError, TaskFileError
from ftp.study import load_sweep
from ftp.study.engine import CONNECT_TIMEOUT_S, dask_client, max_workers
from ftp.study.point import PointOutcome, PointRow
from ftp.study.run import COLUMNS, check_sweep_dir
from ftp.study.spec import MAX_FIELD_PARTS
from ftp.study.store import POINT_FILE, PointStore, read_regular

settings.register_profile(
    "sweep-fuzz-ci", max_examples=2000, deadline=10_000, suppress_health_check=list(HealthCheck)
)
settings.register_profile(
    "sweep-fuzz-default", max_examples=100, deadline=10_000, suppress_health_check=list(HealthCheck)
)
PROFILE = settings.get_profile(
    "sweep-fuzz-ci" if os.environ.get("CI") == "true" else "sweep-fuzz-default"
)
OUTCOMES: Counter[str] = Counter()

ONE_POINT = '[[vary]]\nfield = "limits.upper.2"\nvalues = [150]\n'


def refusal(argv: list[Any]) -> str:
    """The one ``ftp: error:`` line of a command that must exit 2."""
    code, _, err = run_captured(argv)
    lines = stderr_lines(err)
    assert code == 2 and len(lines) == 1 and lines[0].startswith("ftp: error: "), err
    assert "Traceback" not in err
    return lines[0]


def outcome(row: PointRow, files: dict[str, str]) -> PointOutcome:
    """A point's outcome with the given result files and a manifest of them, last."""
    data = {name: text.encode() for name, text in files.items()}
    listed = {name: {"bytes": len(content)} for name, content in data.items()}
    data["manifest.json"] = json.dumps({"files": listed}).encode()
    return PointOutcome(row, data)


ROW = PointRow(True, True, 1.0, "certificate")
FIRST = outcome(ROW, {"trajectory.csv": "t\n0\n", "summary.json": "{}", "plan.npz": "x"})
SECOND = outcome(PointRow(False), {"summary.json": '{"b": 1}', "plan.npz": "y"})


# ----------------------------------------------------------- DIR and DIR/pNNN


def test_a_symlinked_point_directory_is_refused_and_its_target_untouched(tmp_path: Path) -> None:
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "guide.md").write_text("keep me\n")
    out = tmp_path / "O"
    out.mkdir()
    (out / "p000").symlink_to(docs)
    line = refusal(["sweep", sweep_file(tmp_path, ONE_POINT), "--out", out, "-q"])
    assert f"{out / 'p000'}: is a symbolic link (to {docs})" in line, line
    assert sorted(p.name for p in docs.iterdir()) == ["guide.md"]  # no lock, nothing removed
    assert (docs / "guide.md").read_text() == "keep me\n"


def test_a_point_directory_that_is_a_file_is_refused(tmp_path: Path) -> None:
    store = PointStore(tmp_path)
    (tmp_path / "p000").write_text("mine\n")
    with pytest.raises(FtpError, match="p000: is a regular file, not a point's directory"):
        store.inspect("p000")
    assert (tmp_path / "p000").read_text() == "mine\n"


def test_a_users_file_beside_a_point_survives_a_new_result(tmp_path: Path) -> None:
    store = PointStore(tmp_path)
    store.record("p001", "k1", {"a": 1}, FIRST)
    (tmp_path / "p001" / "notes.txt").write_text("my notes\n")
    assert store.done("p001", "k1") == ROW
    store.record("p001", "k2", {"a": 1}, SECOND)  # another key: the earlier files replaced
    names = sorted(p.name for p in (tmp_path / "p001").iterdir())
    assert names == ["manifest.json", "notes.txt", "plan.npz", "point.json", "summary.json"]
    assert (tmp_path / "p001" / "notes.txt").read_text() == "my notes\n"
    assert (tmp_path / "p001" / "plan.npz").read_text() == "y"  # trajectory.csv was ftp's: gone
    record = json.loads((tmp_path / "p001" / POINT_FILE).read_text())
    assert record["key"] == "k2" and "notes.txt" not in record["files"]
    assert store.done("p001", "k2") == PointRow(False) and store.done("p001", "k1") is None


def test_a_directory_ftp_did_not_write_is_refused(tmp_path: Path) -> None:
    out = tmp_path / "O"
    (out / "p000").mkdir(parents=True)
    (out / "p000" / "notes.txt").write_text("mine\n")
    path = sweep_file(tmp_path, ONE_POINT)
    line = refusal(["sweep", path, "--out", out, "-q"])
    assert f"{out / 'p000'}: holds files ftp did not write (notes.txt)" in line, line
    (out / "p000" / "notes.txt").unlink()
    (out / "thesis.tex").write_text("mine\n")  # DIR itself: a user's folder
    line = refusal(["sweep", path, "--out", out, "-q"])
    assert "not empty and not an ftp sweep (it holds thesis.tex)" in line, line
    assert (out / "thesis.tex").read_text() == "mine\n"


def test_an_ftp_sweep_directory_may_hold_a_users_files(tmp_path: Path) -> None:
    header = ",".join(["id", "limits.upper.2", *COLUMNS])
    (tmp_path / "notes.txt").write_text("mine\n")
    with pytest.raises(FtpError, match="not an ftp sweep"):
        check_sweep_dir(tmp_path)
    (tmp_path / "sweep.csv").write_text(header + "\n")
    check_sweep_dir(tmp_path)  # an ftp sweep: accepted; notes.txt is never touched
    (tmp_path / "sweep.csv").write_text("id,mine\n")
    with pytest.raises(FtpError, match="not an ftp sweep"):
        check_sweep_dir(tmp_path)
    (tmp_path / "sweep.csv").unlink()
    (tmp_path / "sweep.csv").symlink_to(tmp_path / "notes.txt")
    with pytest.raises(FtpError, match="symbolic link"):
        check_sweep_dir(tmp_path)


def test_a_result_file_no_record_lists_is_not_overwritten(tmp_path: Path) -> None:
    store = PointStore(tmp_path)
    store.record("p000", "k", {}, SECOND)  # lists summary.json and plan.npz only
    (tmp_path / "p000" / "trajectory.csv").write_text("my trajectory\n")
    with pytest.raises(FtpError, match="trajectory.csv: not written by ftp"):
        store.record("p000", "k2", {}, FIRST)
    assert (tmp_path / "p000" / "trajectory.csv").read_text() == "my trajectory\n"


def test_a_killed_write_leaves_a_pending_record_of_every_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Killed after the pending record: its files are ftp's, the point is not done."""
    import ftp.study.store as store_module

    store = PointStore(tmp_path)

    def killed(directory: Path, files: dict[str, bytes], remove: Any) -> None:
        (Path(directory) / "trajectory.csv").write_bytes(files["trajectory.csv"])
        raise KeyboardInterrupt  # after one file was moved in

    with monkeypatch.context() as patch:
        patch.setattr(store_module, "write_files", killed)
        with pytest.raises(KeyboardInterrupt):
            store.record("p000", "k", {}, FIRST)
    assert store.done("p000", "k") is None
    state = store.inspect("p000")
    assert state.record is not None and state.record["pending"] is True
    assert {"trajectory.csv", "summary.json", "plan.npz"} <= state.owned
    store.record("p000", "k", {}, FIRST)  # the re-run replaces them: no refusal
    assert store.done("p000", "k") == ROW


# ----------------------------------------------------------------- resume state


def _finishes(function: Any, seconds: float) -> Any:
    """``function()``'s value or exception, asserting it returns within ``seconds``."""
    result: dict[str, Any] = {}

    def target() -> None:
        try:
            result["value"] = function()
        except BaseException as exc:  # noqa: BLE001 - handed to the test
            result["error"] = exc

    thread = threading.Thread(target=target, daemon=True)
    thread.start()
    thread.join(seconds)
    assert not thread.is_alive(), f"still running after {seconds} s"
    return result


def test_a_fifo_point_json_is_refused_without_blocking(tmp_path: Path) -> None:
    (tmp_path / "p000").mkdir()
    fifo = tmp_path / "p000" / POINT_FILE
    os.mkfifo(fifo)
    store = PointStore(tmp_path)
    result = _finishes(lambda: store.done("p000", "k"), 10)
    error = result.get("error")
    assert isinstance(error, FtpError) and "point.json: is a FIFO" in str(error), result
    assert _finishes(lambda: read_regular(fifo, 100), 10)["error"].reason.startswith("is a FIFO")


def test_a_point_json_linked_to_dev_zero_is_not_read(tmp_path: Path) -> None:
    (tmp_path / "p000").mkdir()
    (tmp_path / "p000" / POINT_FILE).symlink_to("/dev/zero")
    store = PointStore(tmp_path)
    result = _finishes(lambda: store.done("p000", "k"), 10)
    assert isinstance(result.get("error"), FtpError), result
    assert "point.json: is a symbolic link" in str(result["error"])
    with pytest.raises(ResultFileError, match="is a character device"):
        read_regular("/dev/zero", 1 << 20, follow=True)  # followed, still not a regular file
    with pytest.raises(ResultFileError, match="is a symbolic link"):
        read_regular(tmp_path / "p000" / POINT_FILE, 1 << 20)


@pytest.mark.parametrize(
    "content",
    [b"[" * 100_000 + b"]" * 100_000, b"{" * 3, b"\xff\xfe", b" " * (2 << 20), b"[]"],
    ids=["100k-deep", "not-json", "not-utf8", "too-large", "not-a-record"],
)
def test_a_damaged_point_json_is_not_done_and_is_replaced(tmp_path: Path, content: bytes) -> None:
    store = PointStore(tmp_path)
    store.record("p000", "k", {}, FIRST)
    assert store.done("p000", "k") == ROW  # non-vacuous: the same point, intact, is done
    (tmp_path / "p000" / POINT_FILE).write_bytes(content)
    assert store.done("p000", "k") is None
    store.record("p000", "k", {}, FIRST)
    assert store.done("p000", "k") == ROW


def test_ftp_plan_into_a_point_directory_makes_it_not_done(tmp_path: Path) -> None:
    """``ftp plan --out O/p000`` with another task: its files, not the point's."""
    # the point at 50 Hz: its files are the point, not its verdict
    path = sweep_file(tmp_path, ONE_POINT, SMALL_PLANAR_SET + '"controller.rate_hz" = 50.0\n')
    sweep = load_sweep(path)
    point = sweep.points()[0]
    assert point.task.controller.rate_hz == 50.0
    store = PointStore(tmp_path / "O")
    from ftp.study.point import plan_point

    store.record(point.id, "key", dict(point.values), plan_point(point.task))
    assert store.done(point.id, "key") is not None
    planned = (tmp_path / "O" / point.id / "task.json").read_bytes()
    other = tmp_path / "other.toml"
    text = SHIPPED.read_text().replace('"../robots/', f'"{ROOT}/robots/')
    other.write_text(text.replace("steps = 200", "steps = 12"))
    argv = ["plan", other, "--out", tmp_path / "O" / point.id, "--spacing", "4", "--no-certify"]
    code, _, err = run_captured([*argv, "-q"])
    assert code in (0, 3), err
    assert (tmp_path / "O" / point.id / POINT_FILE).exists()  # left behind by ftp plan
    assert store.done(point.id, "key") is None  # its manifest is not the point's
    assert (tmp_path / "O" / point.id / "task.json").read_bytes() != planned
    store.record(point.id, "key", dict(point.values), plan_point(point.task))  # replaced
    assert store.done(point.id, "key") is not None


# ------------------------------------------------------------------------- Dask


@pytest.fixture
def peer(request: pytest.FixtureRequest) -> Iterator[str]:
    """A TCP server on 127.0.0.1 that accepts and sends ``request.param`` (then stays silent)."""
    payload: bytes = request.param
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(16)
    server.settimeout(0.2)
    stop = threading.Event()
    held: list[socket.socket] = []

    def serve() -> None:
        while not stop.is_set():
            try:
                conn, _ = server.accept()
            except (TimeoutError, OSError):
                continue
            held.append(conn)
            if payload:
                conn.sendall(payload)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    try:
        yield f"tcp://127.0.0.1:{server.getsockname()[1]}"
    finally:
        stop.set()
        thread.join(5)
        for conn in held:
            conn.close()
        server.close()


FRAMES = {
    "silent": b"",
    "cut-short": b"\x10" + b"\x00" * 7 + b"\x01" + b"\x00" * 7,  # 16 bytes announced, 8 sent
    "bogus-frame": b"\x08" + b"\x00" * 7 + b"\x02" + b"\x00" * 7,  # struct.error
    "huge-length": b"garbage!" * 4,  # a frame of 2 EiB
}


@pytest.mark.parametrize("peer", list(FRAMES.values()), ids=list(FRAMES), indirect=True)
def test_a_scheduler_that_never_speaks_dask_is_refused_in_time(peer: str) -> None:
    def connect() -> str:
        with dask_client(scheduler=peer):
            return "connected to a peer that is no scheduler"

    result = _finishes(connect, CONNECT_TIMEOUT_S + 5)  # distributed alone: a hang
    error = result.get("error")
    assert isinstance(error, FtpError), result
    assert str(error).startswith(f"--scheduler {peer}: cannot connect to a Dask scheduler")
    assert "\n" not in str(error)


@pytest.mark.parametrize("peer", [b""], ids=["silent"], indirect=True)
def test_ftp_sweep_on_a_silent_scheduler_exits_2_in_time(tmp_path: Path, peer: str) -> None:
    argv = ["sweep", sweep_file(tmp_path, ONE_POINT), "--out", tmp_path / "O", "-q"]
    result = _finishes(lambda: refusal([*argv, "--scheduler", peer]), CONNECT_TIMEOUT_S + 5)
    assert "error" not in result, result
    assert "cannot connect to a Dask scheduler there within 10 s" in result["value"], result
    assert not (tmp_path / "O").exists()  # nothing written


def test_more_workers_than_cpus_is_refused_before_any_work(tmp_path: Path) -> None:
    most = max_workers()
    path = sweep_file(tmp_path, ONE_POINT)
    line = refusal(["sweep", path, "--out", tmp_path / "O", "--workers", 10_000])
    assert f"--workers 10000: more than the {most} CPUs of this machine" in line
    assert f"valid: 1 to {most}" in line
    line = refusal(["sweep", path, "--out", tmp_path / "O", "--workers", most + 1])
    assert f"--workers {most + 1}" in line
    assert not (tmp_path / "O").exists()


# ------------------------------------------------------------------ sweep files


DEEP = 100_000


@pytest.mark.parametrize(
    ("body", "field"),
    [
        (f'[[vary]]\nfield = "{".".join(["a"] * DEEP)}"\nvalues = [1]\n', "vary.0.field"),
        (f'[set]\n"{".".join(["a"] * DEEP)}" = 1\n' + ONE_POINT, "set.a.a.a"),
        ("[set]\n" + ".".join(["a"] * DEEP) + " = 1\n" + ONE_POINT, "file"),
        ("[set]\n" + ".".join(['"a,"'] * DEEP) + " = 1\n" + ONE_POINT, "file"),
        ("[" + ".".join(["set"] * DEEP) + "]\n" + ONE_POINT, "file"),
        ("[set]\nx = " + "{a=" * 40 + "1" + "}" * 40 + "\n" + ONE_POINT, "set.x.a.a"),
        ('[[vary]]\nfield = "task.steps"\nvalues = [' + "[" * 200 + "]" * 200 + "]\n", "vary.0"),
        ('[[vary]]\nfield = "task.steps"\nvalues = [' + "[" * DEEP + "]" * DEEP + "]\n", "file"),
    ],
    ids=["vary", "set-quoted", "set-bare", "set-quoted-parts", "header", "inline", "value", "toml"],
)
def test_deep_fields_are_refused_in_linear_time(tmp_path: Path, body: str, field: str) -> None:
    path = tmp_path / "sweep.toml"
    path.write_text(f"task = {str(SHIPPED)!r}\n{body}")
    clock = time.monotonic()
    with pytest.raises(TaskFileError) as caught:
        load_sweep(path)
    assert time.monotonic() - clock < 5.0
    assert str(caught.value).startswith(f"{path}: [{field}"), str(caught.value)[:200]
    assert len(str(caught.value)) < 400  # a short excerpt, not the 100k parts


def test_fields_up_to_the_bound_still_lead_into_the_task(tmp_path: Path) -> None:
    deepest = ".".join(["robot", "args", *["x"] * (MAX_FIELD_PARTS - 2)])
    path = sweep_file(tmp_path, f'[[vary]]\nfield = "{deepest}"\nvalues = [1]\n', fixed="")
    assert load_sweep(path).fields == [deepest]  # MAX_FIELD_PARTS parts: accepted
    with pytest.raises(TaskFileError, match="more than 16 dotted parts"):
        load_sweep(sweep_file(tmp_path, f'[[vary]]\nfield = "{deepest}.y"\nvalues = [1]\n'))
    for index in ("²", "9" * 5000):  # a unicode digit, an index of 5,000 digits
        path = sweep_file(tmp_path, f'[[vary]]\nfield = "path.points.{index}"\nvalues = [1]\n')
        with pytest.raises(TaskFileError, match=r"\[vary\.0\.field\]"):
            load_sweep(path).points()


def test_a_xacro_error_names_the_sweep_file_and_field(tmp_path: Path) -> None:
    path = tmp_path / "sweep.toml"
    path.write_text(
        f"task = {str(TASKS / 'rmms_circle.toml')!r}\n"
        '[[vary]]\nfield = "robot.args.link3_length"\nvalues = [0.327, "abc"]\n'
    )
    line = refusal(["sweep", path, "--out", tmp_path / "O", "-q"])
    assert line.startswith(f"ftp: error: {path}: [vary.0.field] makes point p001"), line
    assert "robot.args.link3_length = 'abc'" in line and "cannot expand xacro" in line
    assert not (tmp_path / "O").exists()


def test_a_fifo_sweep_file_is_refused_without_blocking(tmp_path: Path) -> None:
    fifo = tmp_path / "sweep.toml"
    os.mkfifo(fifo)
    result = _finishes(lambda: load_sweep(fifo), 10)
    assert isinstance(result.get("error"), TaskFileError), result
    assert str(result["error"]) == f"{fifo}: [file] is a FIFO, not a regular file"


@pytest.mark.parametrize(
    ("name", "reason"),
    [("a" * 300 + ".toml", "cannot be read: File name too long"), ("a\0b.toml", "not found")],
)
def test_an_unusable_sweep_file_name_is_one_error(tmp_path: Path, name: str, reason: str) -> None:
    with pytest.raises(TaskFileError, match=reason):
        load_sweep(tmp_path / name)


# ------------------------------------------------------------------------- fuzz


SHIPPED_SWEEPS = sorted((ROOT / "sweeps").glob("*.toml"))


def _absolute(document: dict[str, Any], path: Path) -> dict[str, Any]:
    document["task"] = str((path.parent / document["task"]).resolve())
    return document


SWEEP_DOCUMENTS = [_absolute(tomllib.loads(p.read_text()), p) for p in SHIPPED_SWEEPS]
HOSTILE = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.booleans(),
    st.text(max_size=12),
    st.sampled_from(["", ".", "a..b", "x" * 300, "path.points.²", "task." * 40 + "steps"]),
    st.just([]),
    st.lists(st.floats(allow_nan=True), max_size=4),
    st.just({}),
    st.just([[[[[[[[[[[[[[[[[[[1.0]]]]]]]]]]]]]]]]]]]),
)


@st.composite
def mutated_sweep(draw: st.DrawFn) -> dict[str, Any]:
    """A shipped sweep with values retyped, keys renamed or dropped, fields dotted deeply."""
    document = document_copy(draw(st.sampled_from(SWEEP_DOCUMENTS)))
    for _ in range(draw(st.integers(0, 3))):
        paths = list(document_paths(document))
        path = draw(st.sampled_from(paths))
        parent = document
        for key in path[:-1]:
            parent = parent[key]
        action = draw(st.sampled_from(["retype", "rename", "drop", "dot"]))
        if action == "retype" or not isinstance(parent, dict):
            parent[path[-1]] = document_copy(draw(HOSTILE))
        elif action == "rename":
            parent[draw(st.text(max_size=10))] = parent.pop(path[-1])
        elif action == "drop":
            del parent[path[-1]]
        else:
            parts = draw(st.integers(1, 40))
            parent[path[-1]] = ".".join([str(parent[path[-1]])] * parts)
    return document


TEXT_MUTATIONS = st.sampled_from(
    [
        "",
        "\n" + ".".join(["z"] * 500) + " = 1\n",
        "\nq = " + "[" * 3000 + "]" * 3000 + "\n",
        "\n[[[",
        "\x00",
        '\n[set]\n"' + "a." * 30 + 'b" = 1\n',
    ]
)


@settings(PROFILE)
@given(
    document=mutated_sweep(),
    extra=st.one_of(st.just(""), TEXT_MUTATIONS),
    cut=st.integers(0, 40),
)
def test_mutated_sweeps_load_or_raise_ftp_errors(
    tmp_path_factory: pytest.TempPathFactory, document: dict[str, Any], extra: str, cut: int
) -> None:
    text = document_toml(document) + extra
    if cut == 1:  # sometimes cut short
        text = text[: len(text) // 2]
    path = tmp_path_factory.mktemp("fuzz") / "sweep.toml"
    path.write_bytes(text.encode("utf-8", "surrogatepass"))
    try:
        sweep = load_sweep(path)
    except ftp.FtpError as exc:
        assert "\n" not in str(exc).strip() or "TOML" in str(exc), str(exc)[:300]
        result = f"{type(exc).__name__} (load)"
    else:
        assert isinstance(sweep, ftp.study.Sweep) and sweep.axes
        result = "sweep"
        if sweep.size <= 64:  # the grid too: every point a task, or one FtpError
            try:
                points = sweep.points()
            except ftp.FtpError as exc:
                result = f"{type(exc).__name__} (points)"
            else:
                assert len(points) == sweep.size
                result = "points"
    OUTCOMES[result] += 1
    event(result)


def teardown_module() -> None:
    """Print the fuzz outcomes by class (run with ``-s`` to see them)."""
    print("\nsweep fuzz outcomes:", dict(sorted(OUTCOMES.items())))
