"""A result directory as a set: manifest digests, trajectory.csv as run, the lock.

``ftp verify`` and ``ftp view`` must run the ``trajectory.csv`` a controller
runs, refuse it when it differs from what was planned or is malformed, and
never let a verification of one plan stand beside another plan's files.
"""

from __future__ import annotations

import hashlib
import io
import json
import re
import shutil
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import (
    ROOT,
    SHIPPED,
    rewrite_result_file,
    run_captured,
    stderr_lines,
    trajectory_csv,
)

import ftp
from ftp.io import sha256_hex
from ftp.results import (
    MANIFEST,
    URDF_MAX_BYTES,
    VERIFY_FILES,
    load_plan_arrays,
    load_saved_plan,
    load_verification,
    plan_files,
    save_plan,
)

QUICK = ["--instants", "1", "--no-figures", "-q"]
JOINTS = "t,joint1,joint2,joint3"


@pytest.fixture(scope="module")
def planned(tmp_path_factory: pytest.TempPathFactory, planar_plan: ftp.Plan) -> Path:
    out = tmp_path_factory.mktemp("results") / "planned"
    save_plan(planar_plan, out, figures=False)
    return out


@pytest.fixture()
def copy(tmp_path: Path, planned: Path) -> Path:
    out = tmp_path / "copy"
    shutil.copytree(planned, out)
    return out


def csv_rows(out: Path) -> list[str]:
    return (out / "trajectory.csv").read_text().splitlines()


def edit_cell(
    out: Path, line: int, column: int, text: str | None = None, delta: float = 0.0
) -> bytes:
    """``trajectory.csv`` with one cell replaced (``text``) or moved by ``delta``."""
    rows = csv_rows(out)
    cells = rows[line - 1].split(",")
    cells[column] = text if text is not None else repr(float(cells[column]) + delta)
    rows[line - 1] = ",".join(cells)
    return ("\n".join(rows) + "\n").encode()


def one_error(err: str) -> str:
    lines = stderr_lines(err)
    assert len(lines) == 1, err
    assert lines[0].startswith("ftp: error:") and "Traceback" not in err
    return lines[0]


def test_manifest_lists_every_file_with_its_digest(planned: Path) -> None:
    manifest = json.loads((planned / MANIFEST).read_text())
    assert manifest["format"] == "ftp-result/1"
    names = {p.name for p in planned.iterdir()} - {MANIFEST}
    assert set(manifest["files"]) == names
    assert {"trajectory.csv", "plan.npz", "task.json", "robot.urdf", "summary.json"} <= names
    for name, entry in manifest["files"].items():
        data = (planned / name).read_bytes()
        assert entry == {"sha256": sha256_hex(data), "bytes": len(data)}


def test_plan_files_are_the_bytes_save_plan_writes(planned: Path, planar_plan: ftp.Plan) -> None:
    """The pure file set: exactly the directory's files, in write order, the index last."""
    files = plan_files(planar_plan, figures=False)
    on_disk = {p.name: p.read_bytes() for p in planned.iterdir() if p.name != ".ftp-lock"}
    assert files == on_disk
    assert list(files)[0] == "trajectory.csv" and list(files)[-1] == MANIFEST
    listed = json.loads(files[MANIFEST])["files"]
    assert listed == {
        name: {"sha256": hashlib.sha256(data).hexdigest(), "bytes": len(data)}
        for name, data in files.items()
        if name != MANIFEST
    }
    # non-vacuity: one byte more in plan.npz and neither the directory nor the listing matches
    grown = {**files, "plan.npz": files["plan.npz"] + b"\0"}
    assert grown != on_disk
    assert listed["plan.npz"]["sha256"] != hashlib.sha256(grown["plan.npz"]).hexdigest()


def test_untouched_copy_verifies(copy: Path) -> None:
    # the non-vacuity check of the refusals below: the same directory, unedited, passes
    code, _, err = run_captured(["verify", copy, *QUICK])
    assert code == 0, err
    assert load_verification(copy) is not None


def test_csv_moved_by_half_a_radian_is_refused(copy: Path) -> None:
    (copy / "trajectory.csv").write_bytes(edit_cell(copy, 50, 2, delta=0.5))
    code, _, err = run_captured(["verify", copy, *QUICK])
    assert code == 2
    line = one_error(err)
    assert f"{copy / 'trajectory.csv'}:" in line and "changed since it was planned" in line
    assert not (copy / "verify.json").exists()
    code, _, err = run_captured(["view", copy, "--html", copy.parent / "x.html"])
    assert code == 2 and "trajectory.csv" in one_error(err)
    assert not (copy.parent / "x.html").exists()


@pytest.mark.parametrize("consistent", [False, True])
def test_csv_with_a_nan_is_refused(copy: Path, consistent: bool) -> None:
    content = edit_cell(copy, 7, 3, text="nan")
    if consistent:
        rewrite_result_file(copy, "trajectory.csv", content)
    else:
        (copy / "trajectory.csv").write_bytes(content)
    code, _, err = run_captured(["verify", copy, *QUICK])
    assert code == 2
    line = one_error(err)
    if consistent:
        assert "trajectory.csv: line 7, column joint3: 'nan' is not finite" in line
    else:  # the digest is checked before parsing: nothing of a changed file is quoted
        assert "trajectory.csv: changed since it was planned" in line and "'nan'" not in line
    assert not (copy / "verify.json").exists()


def test_csv_with_a_wrong_header_is_refused(copy: Path) -> None:
    data = (copy / "trajectory.csv").read_bytes().replace(b"joint2", b"elbow", 1)
    rewrite_result_file(copy, "trajectory.csv", data)
    code, _, err = run_captured(["verify", copy, *QUICK])
    assert code == 2
    line = one_error(err)
    assert "header 't,joint1,elbow,joint3'" in line and f"(valid: {JOINTS})" in line


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda rows: rows[:-1], "{short} rows, the plan has {steps} steps"),
        (lambda rows: [*rows[:3], rows[3] + ",0.0", *rows[4:]], "line 4: 5 columns, expected 4"),
        (lambda rows: [*rows[:5], rows[5] + "x", *rows[6:]], "line 6, column joint3: "),
        (
            lambda rows: [rows[0], "1e-6" + rows[1][rows[1].index(",") :], *rows[2:]],
            "line 2, column t: 1e-06 s is not the plan's step time 0.0 s",
        ),
        (lambda rows: [*rows[:3], rows[4], rows[3], *rows[5:]], "line 5, column t: times must"),
    ],
)
def test_csv_shape_and_times_are_checked(copy: Path, edit, message: str) -> None:
    rows = csv_rows(copy)
    message = message.format(short=len(rows) - 2, steps=len(rows) - 1)
    rewrite_result_file(copy, "trajectory.csv", ("\n".join(edit(rows)) + "\n").encode())
    code, _, err = run_captured(["verify", copy, *QUICK])
    assert code == 2
    assert message in one_error(err)


def test_oversized_csv_is_refused_before_parsing(copy: Path) -> None:
    size = (copy / "trajectory.csv").stat().st_size
    rewrite_result_file(copy, "trajectory.csv", b"t" * (10 * size + 1_000_000))
    code, _, err = run_captured(["verify", copy, *QUICK])
    assert code == 2
    assert "bytes, more than the" in one_error(err)


def test_verify_runs_the_csv_as_written(copy: Path, planar_plan: ftp.Plan) -> None:
    # joint2 moved by 0.5 rad on every row, in the CSV and consistently in the
    # manifest: plan.npz still holds the planned trajectory, but the CSV is
    # what a controller runs, so the verification must fail
    assert planar_plan.trajectory is not None
    moved = planar_plan.trajectory + np.array([0.0, 0.5, 0.0])
    rewrite_result_file(
        copy, "trajectory.csv", trajectory_csv(planar_plan.times, moved, planar_plan.joint_names)
    )
    saved = load_saved_plan(copy)
    assert saved.trajectory is not None
    np.testing.assert_array_equal(saved.trajectory, moved)
    code, _, err = run_captured(["verify", copy, *QUICK])
    assert code == 4, err
    assert "without any failure: t = 0.000 s: tracking" in err
    summary = json.loads((copy / "verify.json").read_text())
    assert summary["all_tolerated"] is False
    assert summary["trajectory_sha256"] == sha256_hex((copy / "trajectory.csv").read_bytes())


@pytest.mark.parametrize("name", ["plan.npz", "task.json", "robot.urdf"])
def test_other_plan_files_are_checked(copy: Path, name: str) -> None:
    data = bytearray((copy / name).read_bytes())
    data[len(data) // 2] ^= 0x01  # one bit, same size
    (copy / name).write_bytes(bytes(data))
    code, _, err = run_captured(["verify", copy, *QUICK])
    assert code == 2
    line = one_error(err)
    assert f"{copy / name}: changed since it was planned" in line


def test_missing_manifest_is_refused(copy: Path) -> None:
    (copy / MANIFEST).unlink()
    code, _, err = run_captured(["verify", copy, *QUICK])
    assert code == 2
    assert "manifest.json: missing" in one_error(err)


def test_verify_json_carries_the_digests(copy: Path) -> None:
    code, _, err = run_captured(["verify", copy, "--instants", "2", "-q"])
    assert code == 0, err
    summary = json.loads((copy / "verify.json").read_text())
    assert summary["trajectory_sha256"] == sha256_hex((copy / "trajectory.csv").read_bytes())
    assert summary["manifest_sha256"] == sha256_hex((copy / MANIFEST).read_bytes())
    assert set(summary["figures"]) == set(VERIFY_FILES[1:])
    for name, digest in summary["figures"].items():
        assert sha256_hex((copy / name).read_bytes()) == digest
    assert load_verification(copy) == summary


def test_a_verification_of_another_plan_is_ignored_and_removed(
    tmp_path: Path, copy: Path, planar_task: ftp.Task
) -> None:
    assert run_captured(["verify", copy, *QUICK])[0] == 0
    verified = (copy / "verify.json").read_bytes()
    other = tmp_path / "other"
    code, _, err = run_captured(
        ["plan", SHIPPED, "--out", other, "--steps", "30", "--spacing", "2", "--no-figures", "-q"]
    )
    assert code in (0, 3), err
    (other / "verify.json").write_bytes(verified)  # as a kill mid-swap or a copy might leave
    assert load_verification(other) is None
    assert load_verification(copy) is not None  # non-vacuity: it is valid where it was made
    load_saved_plan(other)
    assert not (other / "verify.json").exists()


def test_replanning_never_leaves_an_earlier_verification(tmp_path: Path) -> None:
    out = tmp_path / "plan"
    # a candidate (not certified) verified at 50 Hz: the files are the point, not the verdict
    plan_args = ["plan", SHIPPED, "--out", out, "--no-figures", "--no-certify", "-q"]
    assert run_captured([*plan_args, "--steps", "20", "--spacing", "4"])[0] == 0
    assert run_captured(["verify", out, "--instants", "2", "--rate", "50", "-q"])[0] == 0
    assert all((out / name).is_file() for name in VERIFY_FILES)
    old_manifest = (out / MANIFEST).read_bytes()
    assert run_captured([*plan_args, "--steps", "12", "--spacing", "5"])[0] in (0, 3)
    assert (out / MANIFEST).read_bytes() != old_manifest
    assert not any((out / name).exists() for name in VERIFY_FILES)
    assert load_verification(out) is None
    assert not any(p.name.startswith((".ftp-staging", ".ftp-lock")) for p in out.iterdir())


LOCK_HOLDER = """
import sys
from ftp.io import dir_lock
with dir_lock(sys.argv[1]):
    print("locked", flush=True)
    sys.stdin.read()
"""


def test_a_second_writer_is_refused_while_the_lock_is_held(copy: Path, tmp_path: Path) -> None:
    holder = subprocess.Popen(
        [sys.executable, "-c", LOCK_HOLDER, str(copy)],
        cwd=ROOT,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "locked"
        busy = f"{copy} is being written by another ftp process (pid {holder.pid})"
        manifest = (copy / MANIFEST).read_bytes()
        code, _, err = run_captured(
            ["plan", SHIPPED, "--out", copy, "--steps", "30", "--spacing", "2", "-q"]
        )
        assert code == 2 and busy in one_error(err)
        assert (copy / MANIFEST).read_bytes() == manifest  # nothing replaced
        code, _, err = run_captured(["verify", copy, *QUICK])
        assert code == 2 and busy in one_error(err)
        assert not (copy / "verify.json").exists()
    finally:
        holder.send_signal(signal.SIGKILL)  # the lock goes with its holder, however it dies
        holder.wait(timeout=30)
    code, _, err = run_captured(["verify", copy, *QUICK])
    assert code == 0, err
    assert not (copy / ".ftp-lock").exists()
    assert not any(p.name.startswith(".ftp-staging") for p in copy.iterdir())


# -- plan.npz and the JSON files are data: bounded before they are read ---------------------

# the peak RSS since exec: VmHWM of /proc/self/status (getrusage's ru_maxrss
# keeps the forking parent's size across exec, so it measures pytest too)
MEMORY_SCRIPT = """
import re, sys, time
from ftp.cli import main
clock = time.perf_counter()
code = main(sys.argv[1:])
peak = re.search(r"VmHWM:\\s*(\\d+) kB", open("/proc/self/status").read()).group(1)
print(f"maxrss_kib={peak}", file=sys.stderr)
print(f"elapsed_s={time.perf_counter() - clock:.3f}", file=sys.stderr)
sys.exit(code)
"""


def npy_bytes(array: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, array, allow_pickle=array.dtype.hasobject)
    return buf.getvalue()


def npz_of(members: dict[str, bytes]) -> bytes:
    """A deflated zip of ``{member name: bytes}``, as ``np.savez_compressed`` makes them."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for name, content in members.items():
            archive.writestr(name, content)
    return buf.getvalue()


def members_of(out: Path) -> dict[str, bytes]:
    return {k + ".npy": npy_bytes(v) for k, v in load_plan_arrays(out).items()}


def bomb_npz(members: dict[str, bytes], name: str, inflated_bytes: int) -> bytes:
    """``members`` with ``name`` replaced by a zero-filled float array of ``inflated_bytes``.

    A real zip bomb: zeros deflate about 700 to 1, the member's header
    declares its real shape and its zip entry its real size.
    """
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        header, {"descr": "<f8", "fortran_order": False, "shape": (inflated_bytes // 8,)}
    )
    buf = io.BytesIO()
    zeros = bytes(1 << 22)
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=1) as archive:
        for member, content in members.items():
            if member != name:
                archive.writestr(member, content)
        with archive.open(name, "w", force_zip64=True) as fh:
            fh.write(header.getvalue())
            for _ in range(inflated_bytes // len(zeros)):
                fh.write(zeros)
    return buf.getvalue()


def lying_npz(members: dict[str, bytes], name: str, inflated_bytes: int) -> bytes:
    """``members`` with ``name``'s zip entry declaring its true size but inflating to far more.

    The member's header and declared size (local header and central directory)
    are those of the real array; its deflated stream holds the real data
    followed by ``inflated_bytes`` of zeros.
    """
    true = members[name]
    buf = io.BytesIO()
    zeros = bytes(1 << 22)
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=1) as archive:
        for member, content in members.items():
            if member != name:
                archive.writestr(member, content)
        with archive.open(name, "w") as fh:
            fh.write(true)
            for _ in range(inflated_bytes // len(zeros)):
                fh.write(zeros)
    data = bytearray(buf.getvalue())
    with zipfile.ZipFile(io.BytesIO(bytes(data))) as archive:
        local = archive.getinfo(name).header_offset
        central = archive.start_dir  # type: ignore[attr-defined]
    assert data[local : local + 4] == b"PK\x03\x04"
    data[local + 22 : local + 26] = len(true).to_bytes(4, "little")  # uncompressed size
    while data[central + 46 : central + 46 + len(name)] != name.encode():
        lengths = [
            int.from_bytes(data[central + i : central + i + 2], "little") for i in (28, 30, 32)
        ]
        central += 46 + sum(lengths)
    data[central + 24 : central + 28] = len(true).to_bytes(4, "little")
    return bytes(data)


def verify_measured(out: Path) -> tuple[int, str, int, float]:
    """``ftp verify`` in its own process: exit code, stderr, peak RSS [KiB], time [s]."""
    clock = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-c", MEMORY_SCRIPT, "verify", str(out), *QUICK],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    wall = time.perf_counter() - clock
    rss = int(re.search(r"maxrss_kib=(\d+)", proc.stderr).group(1))  # type: ignore[union-attr]
    err = "\n".join(
        line for line in proc.stderr.splitlines() if not line.startswith(("maxrss_", "elapsed_"))
    )
    return proc.returncode, err, rss, wall


PEAK_RSS_LIMIT_KIB = 600 * 1024  # the bombs below inflate to 1 GiB and more


def test_a_rebuilt_npz_of_the_same_arrays_verifies(copy: Path) -> None:
    # non-vacuity of the refusals below: the archive rebuilt by hand is accepted
    rewrite_result_file(copy, "plan.npz", npz_of(members_of(copy)))
    code, err, rss, _ = verify_measured(copy)
    assert code == 0, err
    assert rss < PEAK_RSS_LIMIT_KIB


def test_a_zip_bomb_is_refused_before_it_inflates(copy: Path) -> None:
    inflated = 3 << 30
    bomb = bomb_npz(members_of(copy), "postures.npy", inflated)
    assert len(bomb) < 20 << 20  # small on disk, 3 GiB inflated
    rewrite_result_file(copy, "plan.npz", bomb)  # a hostile directory writes its own manifest
    code, err, rss, wall = verify_measured(copy)
    assert code == 2
    line = one_error(err)
    assert f"{copy / 'plan.npz'}: member 'postures.npy' declares {inflated + 128} bytes" in line
    assert rss < PEAK_RSS_LIMIT_KIB and wall < 30
    assert not (copy / "verify.json").exists()


def test_a_member_that_inflates_past_its_declared_size_is_refused(copy: Path) -> None:
    lying = lying_npz(members_of(copy), "times.npy", 1 << 30)
    rewrite_result_file(copy, "plan.npz", lying)
    code, err, rss, wall = verify_measured(copy)
    assert code == 2
    line = one_error(err)
    assert f"{copy / 'plan.npz'}: member 'times.npy'" in line
    assert rss < PEAK_RSS_LIMIT_KIB and wall < 30


def _object_member(members: dict[str, bytes]) -> dict[str, bytes]:
    return {**members, "joint_names.npy": npy_bytes(np.array(["a", 1, None], dtype=object))}


def _with(name: str, array: np.ndarray):  # type: ignore[no-untyped-def]
    return lambda members: {**members, name: npy_bytes(array)}


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (_object_member, "member 'joint_names.npy': dtype '|O'"),
        (lambda m: {**m, "evil.npy": npy_bytes(np.zeros(3))}, "unexpected member 'evil.npy'"),
        (lambda m: {**m, "notes.txt": b"hello"}, "unexpected member 'notes.txt'"),
        (_with("times.npy", np.zeros(200, dtype=complex)), "member 'times.npy': dtype '<c16'"),
        (_with("times.npy", np.zeros(201)), "member 'times.npy': shape (201,): 201 elements"),
        (_with("trajectory.npy", np.zeros((200, 4))), "shape (200, 4), expected 3 columns"),
        (_with("found.npy", np.array([True])), "shape (1,), expected 0 dimensions"),
        (lambda m: {k: v for k, v in m.items() if k != "found.npy"}, "no member 'found.npy'"),
        (lambda m: {k: v for k, v in m.items() if k != "times.npy"}, "no member 'times.npy'"),
        (lambda m: {"times.npy": b"\x93NUMPY\x01\x00" + b"\xff\xff" + b"{" * 40}, "times.npy"),
    ],
)
def test_tampered_npz_members_are_refused(copy: Path, edit, message: str) -> None:
    rewrite_result_file(copy, "plan.npz", npz_of(edit(members_of(copy))))
    code, _, err = run_captured(["verify", copy, *QUICK])
    assert code == 2
    line = one_error(err)
    assert line.startswith(f"ftp: error: {copy / 'plan.npz'}: ") and message in line


def test_an_npz_that_is_no_zip_is_refused(copy: Path) -> None:
    rewrite_result_file(copy, "plan.npz", b"PK\x03\x04" + b"\x00" * 100)
    code, _, err = run_captured(["verify", copy, *QUICK])
    assert code == 2 and "plan.npz: not an .npz archive" in one_error(err)


@pytest.mark.parametrize("name", ["task.json", "summary.json", MANIFEST])
def test_deeply_nested_json_is_refused(copy: Path, name: str) -> None:
    deep = b"[" * 200_000 + b"]" * 200_000
    if name == MANIFEST:
        (copy / MANIFEST).write_bytes(deep[:400_000])
    else:
        rewrite_result_file(copy, name, deep)
    code, _, err = run_captured(["verify", copy, *QUICK])
    assert code == 2
    line = one_error(err)
    assert f"{copy / name}: nested deeper than 64 levels" in line
    # nesting the parser accepts but the limit does not
    shallow_enough = b"[" * 100 + b"]" * 100
    if name == MANIFEST:
        (copy / MANIFEST).write_bytes(shallow_enough)
    else:
        rewrite_result_file(copy, name, shallow_enough)
    code, _, err = run_captured(["verify", copy, *QUICK])
    assert code == 2 and "nested deeper than 64 levels" in one_error(err)


@pytest.mark.parametrize("table", [[1], "steps", 7, None])
def test_a_task_json_whose_task_is_no_table_is_refused(copy: Path, table: object) -> None:
    task = json.loads((copy / "task.json").read_text())
    task["task"] = table
    rewrite_result_file(copy, "task.json", json.dumps(task).encode())
    code, _, err = run_captured(["verify", copy, *QUICK])
    assert code == 2 and "task.json: [task.steps] must be a positive whole number" in one_error(err)


def test_a_deep_verify_json_is_ignored(copy: Path) -> None:
    assert run_captured(["verify", copy, *QUICK])[0] == 0
    assert load_verification(copy) is not None
    (copy / "verify.json").write_bytes(b'{"a":' * 100_000 + b"1" + b"}" * 100_000)
    assert load_verification(copy) is None


def test_summary_sizes_are_checked(copy: Path) -> None:
    summary = json.loads((copy / "summary.json").read_text())
    summary["preimage_samples_per_step"] = [1] * 5
    rewrite_result_file(copy, "summary.json", json.dumps(summary).encode())
    code, _, err = run_captured(["verify", copy, *QUICK])
    assert code == 2
    line = one_error(err)
    # the plan's arrays no longer fit the 5 samples summary.json records
    assert f"{copy / 'plan.npz'}: " in line and "more than the" in line
    summary["joints"] = "joint1"
    rewrite_result_file(copy, "summary.json", json.dumps(summary).encode())
    code, _, err = run_captured(["verify", copy, *QUICK])
    assert code == 2 and "summary.json: [joints] must be a list" in one_error(err)


def test_a_file_larger_than_its_cap_is_refused_unread(copy: Path) -> None:
    manifest = json.loads((copy / MANIFEST).read_text())
    manifest["files"]["robot.urdf"]["bytes"] = URDF_MAX_BYTES + 1
    (copy / MANIFEST).write_text(json.dumps(manifest))
    code, _, err = run_captured(["verify", copy, *QUICK])
    assert code == 2
    assert f"{copy / 'robot.urdf'}: manifest.json lists {URDF_MAX_BYTES + 1} bytes" in one_error(
        err
    )


def test_the_robot_file_task_json_names_is_not_read(copy: Path, tmp_path: Path) -> None:
    """A hostile task.json may name any file as its robot: untrusted, none is opened."""
    doc = json.loads((copy / "task.json").read_text())
    (source,) = [k for k in doc["robot"] if k in ("urdf", "xacro")]
    elsewhere = tmp_path / "secret.urdf"  # outside the directory
    elsewhere.write_text("not a robot at all")
    doc["robot"][source] = str(elsewhere)
    rewrite_result_file(copy, "task.json", json.dumps(doc).encode())
    code, _, err = run_captured(["verify", copy, *QUICK])
    assert code == 0, err  # the robot came from the directory's own robot.urdf
    # non-vacuity: trusting the directory does open the named file, and it fails
    code, _, err = run_captured(["verify", copy, *QUICK, "--trust-robot-files"])
    notice, error = stderr_lines(err)
    assert code == 2 and "(trusted)" in notice and "cannot parse URDF" in error
    assert "secret.urdf" in error


def test_step_times_must_be_the_tasks(copy: Path) -> None:
    """plan.npz's times are the task's steps: a directory cannot make failures never fire."""
    doc = json.loads((copy / "task.json").read_text())
    doc["task"]["duration"] = 2 * doc["task"]["duration"]  # the plan's times end halfway
    rewrite_result_file(copy, "task.json", json.dumps(doc).encode())
    code, _, err = run_captured(["verify", copy, *QUICK])
    assert code == 2 and "member 'times.npy': not the task's" in one_error(err)


def test_a_relative_result_directory_verifies(copy: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """``make demo``'s form, ``ftp verify out/NAME``: the saved robot is found from there."""
    monkeypatch.chdir(copy.parent)
    code, _, err = run_captured(["verify", copy.name, *QUICK])
    assert code == 0, err


# -- a result directory written before ``found`` existed ----------------------------------------


def _as_before_found(out: Path) -> None:
    """Rewrite ``out`` as ftp wrote it before ``found``: its verdict as ``fault_tolerant``."""
    members = members_of(out)
    members["fault_tolerant.npy"] = members.pop("found.npy")
    rewrite_result_file(out, "plan.npz", npz_of(members))
    summary = json.loads((out / "summary.json").read_text())
    summary["fault_tolerant"] = summary.pop("found")
    rewrite_result_file(out, "summary.json", json.dumps(summary).encode())


def test_a_directory_from_before_found_is_still_verified(copy: Path) -> None:
    summary = json.loads((copy / "summary.json").read_text())
    # the planar plan is the planner's alone: a candidate, not called fault tolerant
    assert (summary["found"], summary["certified"], summary["fault_tolerant"]) == (
        True,
        False,
        False,
    )
    _as_before_found(copy)
    saved = load_saved_plan(copy)
    assert saved.found and not saved.certified and not saved.fault_tolerant
    assert saved.trajectory is not None
    assert run_captured(["verify", copy, *QUICK])[0] == 0


def test_a_summary_whose_verdicts_disagree_is_refused(copy: Path) -> None:
    summary = json.loads((copy / "summary.json").read_text())
    rewrite_result_file(
        copy, "summary.json", json.dumps({**summary, "fault_tolerant": True}).encode()
    )
    code, _, err = run_captured(["verify", copy, *QUICK])
    assert code == 2
    assert "[fault_tolerant] is true, but [found] is true and [certified] false" in one_error(err)
    # plan.npz and summary.json must agree on whether a candidate was found
    rewrite_result_file(copy, "summary.json", json.dumps({**summary, "found": False}).encode())
    code, _, err = run_captured(["verify", copy, *QUICK])
    assert code == 2 and "member 'found.npy' is true, summary.json says false" in one_error(err)
    rewrite_result_file(copy, "summary.json", json.dumps(summary).encode())  # non-vacuity
    assert run_captured(["verify", copy, *QUICK])[0] == 0
