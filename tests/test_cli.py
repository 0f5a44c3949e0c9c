"""The ``ftp`` command line: exit codes, one-line errors, and the result files."""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, SHIPPED, run, stderr_lines

import ftp
from ftp.cli import main

URDF = ROOT / "robots" / "planar3r.urdf"
FTP_SCRIPT = Path(sys.executable).parent / "ftp"
JOINTS = ("joint1", "joint2", "joint3")
FIGURES = ("tolerant_sets.png", "acceptable_set.png", "graph.png", "joints.png")

TASK_HEAD = f"""name = "cli-case"
[robot]
urdf = "{URDF.as_posix()}"
tip = "tip"
"""
LIMITS_AND_OBSTACLE = """
[[obstacles]]
kind = "cylinder"
center = [0.7, 0.0, 0.0]
radius = 0.2
axis = [0.0, 0.0, 1.0]
length = 1.0
[limits]
lower = [-100, -150, -150]
upper = [100, 150, 150]
"""
BAD_SPACE_TASK = (
    TASK_HEAD
    + """[task]
space = "xz"
duration = 10.0
[path]
kind = "polyline"
points = [[1.9319, -0.5176], [1.9319, 0.5176], [2.093, -0.6879]]
closed = true
"""
)
# Like the shipped task, but a circle close to the outer workspace boundary
# (reach 3 m): after a joint failure the remaining 2R arm cannot follow it.
CIRCLE_TASK = (
    TASK_HEAD
    + """[task]
space = "xy"
duration = 10.0
steps = 40
[path]
kind = "circle"
center = [0.0, 0.0]
radius = 2.9
start = [2.9, 0.0]
"""
    + LIMITS_AND_OBSTACLE
    + """[planner]
spacing_deg = 1.0
"""
)


def run_process(args: Sequence[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    command = [str(FTP_SCRIPT)] if FTP_SCRIPT.is_file() else [sys.executable, "-m", "ftp.cli"]
    return subprocess.run(
        [*command, *args], cwd=cwd, capture_output=True, text=True, timeout=120, check=False
    )


def no_staging_left(out: Path) -> bool:
    return not any(p.name.startswith(".ftp-staging") for p in out.iterdir())


def test_info_shipped_task(capsys: pytest.CaptureFixture[str]) -> None:
    assert run(["info", str(SHIPPED)]) == 0
    captured = capsys.readouterr()
    assert "n = 3" in captured.out
    assert "m = 2" in captured.out
    assert "r = 1" in captured.out
    assert "tip" in captured.out
    assert captured.err == ""
    # the estimate is the budget's, computed here from the task independently of the command
    from ftp.planner.budget import SECONDS_PER_EVALUATION, estimate

    task = ftp.load_task(SHIPPED)
    size = estimate(3, 2, task.steps, task.duration, task.settings, task.controller)
    (line,) = [x for x in captured.out.splitlines() if x.startswith("estimate")]
    assert f"about {size.evaluations:.2g} posture evaluations" in line
    value, unit = line.split("~")[1].split()[:2]
    shown = float(value) * {"s": 1, "min": 60, "h": 3600}[unit.rstrip(",")]
    assert shown == pytest.approx(size.evaluations * SECONDS_PER_EVALUATION, rel=0.01)


def test_info_names_the_motion_limits(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Velocity and acceleration limits per joint [deg] (a URDF gives no acceleration limit)."""
    assert run(["info", str(SHIPPED)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert any(x.startswith("acceleration none") for x in lines)
    limited = "[limits]\nacceleration_deg_s2 = [500, 400, 300]"
    text = SHIPPED.read_text().replace("[limits]", limited)
    task = tmp_path / "limited.toml"
    task.write_text(text.replace('"../robots/', f'"{(ROOT / "robots").as_posix()}/'))
    assert run(["info", str(task)]) == 0
    (line,) = [x for x in capsys.readouterr().out.splitlines() if x.startswith("acceleration")]
    names = ftp.load_task(task).build_robot().joint_names
    expected = ", ".join(f"{n} {v}" for n, v in zip(names, (500, 400, 300), strict=True))
    assert line == f"acceleration {expected} deg/s^2 (limits)"


@pytest.mark.parametrize("command", ["info", "plan"])
def test_bad_task_file_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], command: str
) -> None:
    task = tmp_path / "bad_space.toml"
    task.write_text(BAD_SPACE_TASK)
    out = tmp_path / "out"
    args = [command, str(task)] + (["--out", str(out), "-q"] if command == "plan" else [])
    assert run(args) == 2
    captured = capsys.readouterr()
    lines = stderr_lines(captured.err)
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("ftp: error:")
    assert "task.space" in lines[0]
    assert "bad_space.toml" in lines[0]
    assert "Traceback" not in captured.err
    # Nothing was written for a bad input.
    assert not out.exists() or not any(out.iterdir())


def test_nonexistent_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    missing = tmp_path / "nowhere.toml"
    out = tmp_path / "out"
    assert run(["info", str(missing)]) == 2
    assert run(["plan", str(missing), "--out", str(out), "-q"]) == 2
    err = capsys.readouterr().err
    lines = stderr_lines(err)
    assert len(lines) == 2, err
    assert all(line.startswith("ftp: error:") and "nowhere.toml" in line for line in lines)
    assert not out.exists()


def test_unknown_subcommand(capsys: pytest.CaptureFixture[str]) -> None:
    assert run(["frobnicate", str(SHIPPED)]) == 2
    err = capsys.readouterr().err
    assert any(line.startswith("ftp: error:") for line in err.splitlines())
    assert "Traceback" not in err


@pytest.mark.parametrize(
    ("option", "value"), [("--steps", "2"), ("--spacing", "0"), ("--spacing", "-1")]
)
def test_bad_option_values(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], option: str, value: str
) -> None:
    out = tmp_path / "out"
    assert run(["plan", str(SHIPPED), "--out", str(out), option, value, "-q"]) == 2
    lines = stderr_lines(capsys.readouterr().err)
    assert len(lines) == 1 and lines[0].startswith("ftp: error:")
    assert option in lines[0]
    assert not out.exists()


def test_unreachable_path_leaves_no_files(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # The first point is 3.5 m from the base; the arm reaches 3 m.
    task = tmp_path / "unreachable.toml"
    task.write_text(
        TASK_HEAD
        + """[task]
space = "xy"
duration = 10.0
steps = 20
[path]
kind = "polyline"
points = [[3.5, 0.0], [1.5, 0.0]]
[planner]
spacing_deg = 1.0
"""
    )
    out = tmp_path / "out"
    assert run(["plan", str(task), "--out", str(out), "-q"]) == 2
    lines = stderr_lines(capsys.readouterr().err)
    assert len(lines) == 1, lines
    assert lines[0].startswith("ftp: error:")
    assert "[path]" in lines[0] and "unreachable.toml" in lines[0]
    assert not out.exists() or not any(out.iterdir())


def test_subprocess_bad_input_has_no_traceback(tmp_path: Path) -> None:
    task = tmp_path / "bad_space.toml"
    task.write_text(BAD_SPACE_TASK)
    out = tmp_path / "out"
    proc = run_process(["plan", str(task), "--out", str(out), "-q"], tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    lines = stderr_lines(proc.stderr)
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("ftp: error:") and "task.space" in lines[0]
    assert proc.stdout == ""
    assert not out.exists()


def test_subprocess_malformed_urdf_one_line(tmp_path: Path) -> None:
    (tmp_path / "broken.urdf").write_text('<robot name="broken"><link name="a">\n')
    task = tmp_path / "broken.toml"
    task.write_text(
        BAD_SPACE_TASK.replace(f'urdf = "{URDF.as_posix()}"', 'urdf = "broken.urdf"').replace(
            'space = "xz"', 'space = "xy"'
        )
    )
    proc = run_process(["info", str(task)], tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    lines = stderr_lines(proc.stderr)
    assert lines and lines[-1].startswith("ftp: error:") and "robot.urdf" in lines[-1]
    # The contract: ONE line on standard error (no parser noise from the backend).
    assert len(lines) == 1, proc.stderr


def test_plan_shipped_task_small(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "result"
    code = run(["plan", str(SHIPPED), "--out", str(out), "--steps", "20", "--spacing", "4.0", "-q"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "fault_tolerant = true, found = true, certified = true" in captured.out
    assert captured.err == ""

    rows = (out / "trajectory.csv").read_text().splitlines()
    assert rows[0] == "t,joint1,joint2,joint3"
    assert len(rows) == 21
    data = np.array([[float(x) for x in row.split(",")] for row in rows[1:]])
    assert data.shape == (20, 4)
    assert np.all(np.isfinite(data))
    assert data[0, 0] == pytest.approx(0.0) and data[-1, 0] == pytest.approx(10.0)
    assert np.all(np.diff(data[:, 0]) > 0)

    summary = json.loads((out / "summary.json").read_text())
    assert summary["fault_tolerant"] is summary["found"] is summary["certified"] is True
    assert summary["steps"] == 20
    assert summary["joints"] == list(JOINTS)
    assert len(summary["regions_per_step"]) == 20
    assert summary["elapsed_s"] >= 0
    assert "blocking" not in summary

    with np.load(out / "plan.npz", allow_pickle=False) as npz:
        assert npz["trajectory"].shape == (20, 3)
        assert bool(npz["found"])
    for name in FIGURES:
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    assert no_staging_left(out)


def test_plan_no_fault_tolerant_trajectory(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    task = tmp_path / "outer_circle.toml"
    task.write_text(CIRCLE_TASK)
    out = tmp_path / "result"
    code = run(["plan", str(task), "--out", str(out), "--no-figures", "-q"])
    captured = capsys.readouterr()
    assert code == 3, captured.err
    assert "fault_tolerant = false, found = false, P = 40" in captured.out
    assert "no fault-tolerant trajectory" in captured.err
    assert any(joint in captured.err for joint in JOINTS)
    assert "Traceback" not in captured.err

    summary = json.loads((out / "summary.json").read_text())
    assert summary["fault_tolerant"] is summary["found"] is False
    assert summary["steps"] == 40
    blocking = summary["blocking"]
    assert "no fault-tolerant trajectory" in blocking["message"]
    assert blocking["joints"] and set(blocking["joints"]) <= set(JOINTS)
    assert not (out / "trajectory.csv").exists()
    assert (out / "plan.npz").exists()
    assert not any((out / name).exists() for name in FIGURES)
    assert no_staging_left(out)


def test_plan_no_refine_says_none_found_not_none_exists(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    task = tmp_path / "outer_circle.toml"
    task.write_text(CIRCLE_TASK)
    out = tmp_path / "result"
    argv = ["plan", str(task), "--out", str(out), "--no-figures", "-q", "--steps", "20"]
    code = run([a for a in argv if a != "-q"] + ["--no-refine"])  # not quiet: the estimate
    captured = capsys.readouterr()
    assert code == 3, captured.err  # a none all the same
    assert captured.err.startswith("cli-case: estimated about ")
    assert "no fault-tolerant trajectory found at this resolution" in captured.err
    assert "trajectory exists" not in captured.err and "Not re-checked" in captured.err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["blocking"]["not_rechecked"] is True and "refinements" not in summary
    # non-vacuity: without --no-refine the verdict is re-checked and says none exists
    assert run(argv) == 3
    captured = capsys.readouterr()
    assert "no fault-tolerant trajectory exists" in captured.err and "Re-checked" in captured.err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["blocking"]["not_rechecked"] is False and len(summary["refinements"]) == 2


def test_damaged_or_unwritable_results_give_one_line(tmp_path: Path, capsys, planar_plan) -> None:
    from ftp.results import save_plan

    out = tmp_path / "plan"
    save_plan(planar_plan, out, figures=False)
    assert main(["view", str(out), "--html", str(tmp_path)]) == 2  # a directory, not a file
    assert "is a directory" in capsys.readouterr().err
    data = (out / "plan.npz").read_bytes()
    (out / "plan.npz").write_bytes(data[:300])  # truncated
    assert main(["verify", str(out), "-q"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ftp: error:") and "Traceback" not in err and len(err.splitlines()) == 1


def test_verify_reads_the_robot_from_the_directory_unless_trusted(tmp_path: Path, capsys) -> None:
    import shutil
    from dataclasses import replace

    import ftp
    from ftp.results import save_plan

    urdf = tmp_path / "arm.urdf"
    shutil.copy(URDF, urdf)
    text = SHIPPED.read_text().replace('"../robots/planar3r.urdf"', f'"{urdf.as_posix()}"')
    task_file = tmp_path / "task.toml"
    # small (P = 20, 4 deg) and run at 50 Hz: which robot file is read is the point
    task_file.write_text(text + "[controller]\nrate_hz = 50.0\n")
    task = ftp.load_task(task_file)
    assert task.controller.rate_hz == 50.0
    plan = ftp.plan(replace(task, steps=20), task.settings.updated(spacing_deg=4.0))
    assert plan.found
    save_plan(plan, tmp_path / "plan", figures=False)
    assert main(["verify", str(tmp_path / "plan"), "-q", "--no-figures"]) == 0
    urdf.write_text(urdf.read_text().replace('radius="0.01"', 'radius="0.02"'))
    # untrusted, the robot comes from the directory's own robot.urdf: the file
    # task.json names is not read at all, so its change does not matter...
    assert main(["verify", str(tmp_path / "plan"), "-q", "--no-figures"]) == 0
    urdf.unlink()
    assert main(["verify", str(tmp_path / "plan"), "-q", "--no-figures"]) == 0
    capsys.readouterr()
    # ...trusted, the robot file is loaded again and must still be the one planned
    shutil.copy(URDF, urdf)
    urdf.write_text(urdf.read_text().replace('radius="0.01"', 'radius="0.02"'))
    assert main(["verify", str(tmp_path / "plan"), "-q", "--trust-robot-files"]) == 2
    assert "changed since it was planned" in capsys.readouterr().err


def test_version_is_the_package_version(capsys: pytest.CaptureFixture[str]) -> None:
    import ftp

    assert run(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"ftp {ftp.__version__}"
