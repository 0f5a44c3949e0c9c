"""``ftp sweep``: sweep files, the grid, verdicts against ``ftp.plan``, resume, a killed worker.

The sweeps here are the planar 3R task with P = 20 and 4 deg spacing (a point
plans in 1-6 s). Dask runs for real: local clusters of worker processes, a
worker SIGKILLed while it plans, a client interrupted part-way.
"""

from __future__ import annotations

import csv
import json
import os
import pickle
import signal
import subprocess
import time
from dataclasses import replace
from pathlib import Path

import pytest
from conftest import (
    ROOT,
    SHIPPED,
    TASKS,
    ftp_command,
    run_captured,
    stderr_lines,
    subprocess_env,
    sweep_file,
)

import ftp
from ftp.study import load_sweep

#: Three points, mixed verdicts: joint 3's upper limit 150 deg is fault
#: tolerant, 40 and 20 deg are not (joint1 blocks).
MIXED = '[[vary]]\nfield = "limits.upper.2"\nvalues = [150, 40, 20]\n'
#: Four points for the killed worker: two fault tolerant, two not.
FOUR = MIXED.replace("[150, 40, 20]", "[150, 40]") + (
    '[[vary]]\nfield = "obstacles.0.center.0"\nvalues = [0.7, 0.6]\n'
)


def table(out: Path) -> list[dict[str, str]]:
    """``sweep.csv``'s rows, without the wall times."""
    with (out / "sweep.csv").open() as stream:
        rows = list(csv.DictReader(stream))
    for row in rows:
        row.pop("plan_s")
    return rows


@pytest.fixture(scope="module")
def mixed_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, int, str]:
    """The MIXED sweep run uninterrupted on two local workers: (sweep, out, code, stdout)."""
    tmp = tmp_path_factory.mktemp("mixed")
    path = sweep_file(tmp, MIXED)
    code, out, _ = run_captured(["sweep", path, "--out", tmp / "out", "--workers", 2, "-q"])
    return path, tmp / "out", code, out


def test_grid_fields_and_values(tmp_path: Path) -> None:
    vary = (
        '[[vary]]\nfield = "path.points.0"\nvalues = [[1.9, -0.5], [1.9, -0.4]]\n'
        '[[vary]]\nfield = "obstacles.0.radius"\nlinspace = [0.1, 0.2, 3]\n'
    )
    sweep = load_sweep(sweep_file(tmp_path, vary))
    points = sweep.points()
    assert sweep.size == len(points) == 6
    assert [p.id for p in points] == [f"p{k:03d}" for k in range(6)]
    assert sweep.axes[1].values == (0.1, 0.15, 0.2)
    last = points[-1]
    assert dict(last.values) == {"path.points.0": [1.9, -0.4], "obstacles.0.radius": 0.2}
    assert last.task.steps == 20 and last.task.settings.spacing_deg == 4.0
    assert last.task.path.points[0].tolist() == [1.9, -0.4]
    assert last.task.obstacles[0].params["radius"] == 0.2
    template = ftp.load_task(SHIPPED)
    assert last.task.path.points[1:].tolist() == template.path.points[1:].tolist()
    copy = pickle.loads(pickle.dumps(last.task))  # points travel to workers as plain data
    assert copy.document == last.task.document and copy.steps == 20


@pytest.mark.parametrize(
    ("vary", "fixed", "field", "words"),
    [
        ('[[vary]]\nfield = "path.centre"\nvalues = [1]\n', None, "vary.0.field", "centre"),
        ('[[vary]]\nfield = "obstacles.3.center"\nvalues = [1]\n', None, "vary.0.field", "range"),
        ('[[vary]]\nfield = "limits.upper.2"\nvalues = []\n', None, "vary.0.values", "empty"),
        ('[[vary]]\nfield = "task.steps"\nlinspace = [3, 9]\n', None, "vary.0.linspace", "num"),
        ('[[vary]]\nfield = "task.steps"\nlinspace = [3, 9, 2.5]\n', None, "vary.0.linspace", ""),
        ('[[vary]]\nfield = "task.steps"\nvalues = [20, 1]\n', None, "vary.0.field", "p001"),
        ("", None, "vary", "empty"),
        ('[[vary]]\nfield = "task.steps"\nvalues = [20]\nstep = 1\n', None, "vary.0.step", ""),
        (
            '[[vary]]\nfield = "task.steps"\nvalues = [20]\n',
            '[set]\n"task.stepz" = 3\n',
            "set.task.stepz",
            "unknown",
        ),
    ],
)
def test_bad_sweep_file_is_exit_2_naming_the_field(
    tmp_path: Path, vary: str, fixed: str | None, field: str, words: str
) -> None:
    path = sweep_file(tmp_path, vary, fixed if fixed is not None else "")
    code, _, err = run_captured(["sweep", path, "--out", tmp_path / "out"])
    lines = stderr_lines(err)
    assert code == 2 and len(lines) == 1, err
    assert lines[0].startswith(f"ftp: error: {path}: [{field}]"), lines[0]
    assert words in lines[0] and "Traceback" not in err
    assert not (tmp_path / "out").exists()  # nothing half-written


def test_missing_task_file_is_exit_2(tmp_path: Path) -> None:
    path = sweep_file(tmp_path, MIXED, task=TASKS / "nope.toml")
    code, _, err = run_captured(["sweep", path, "--out", tmp_path / "out"])
    assert code == 2 and stderr_lines(err) == [
        f"ftp: error: {path}: [task] task file not found: {TASKS / 'nope.toml'}"
    ]
    assert not (tmp_path / "out").exists()


def test_mixed_verdicts_exit_0_and_the_files(mixed_run: tuple[Path, Path, int, str]) -> None:
    _, out, code, stdout = mixed_run
    assert code == 0, stdout
    assert stdout.startswith("0 of 3 points already done\n")
    assert "1 certified, 2 no fault-tolerant trajectory" in stdout
    rows = table(out)
    assert [r["id"] for r in rows] == ["p000", "p001", "p002"]
    assert [r["limits.upper.2"] for r in rows] == ["150", "40", "20"]
    assert [r["fault_tolerant"] for r in rows] == ["true", "false", "false"]
    assert rows[0]["share_source"] == "certificate" and rows[0]["tolerated_share"] == "1.0"
    assert all(r["share_source"] == "best_effort" for r in rows[1:])
    assert (out / "map.png").read_bytes().startswith(b"\x89PNG")
    for row in rows:
        names = {p.name for p in (out / row["id"]).iterdir()}
        assert {"point.json", "manifest.json", "summary.json", "plan.npz"} <= names


def test_verdicts_equal_plan_of_each_point_alone(mixed_run: tuple[Path, Path, int, str]) -> None:
    path, out, _, _ = mixed_run
    rows = table(out)
    for point, row in zip(load_sweep(path).points(), rows):
        alone = ftp.plan(point.task, best_effort=True)
        assert row["fault_tolerant"] == str(alone.fault_tolerant).lower()
        assert row["found"] == str(alone.found).lower()
        assert row["certified"] == str(alone.certified).lower()
        if alone.found:
            chosen = alone.certificate.rounds[alone.certificate.chosen_round]
            share = chosen.tolerated / chosen.injected
        else:
            share = alone.best_effort.predicted_tolerated
        assert float(row["tolerated_share"]) == pytest.approx(share, abs=1e-6)
        blocking = alone.blocking.blocking_joints if alone.blocking else []
        assert (row["blocking_joints"].split(";") if row["blocking_joints"] else []) == blocking


def completed_points(out: Path) -> int:
    """Points of a sweep's ``out`` whose ``point.json`` is a completion record (not pending)."""
    count = 0
    for record in out.glob("p*/point.json"):
        try:
            count += not json.loads(record.read_text()).get("pending", False)
        except (OSError, ValueError):  # being replaced, or cut short
            pass
    return count


@pytest.mark.slow  # Dask clusters started and stopped (make golden, CI)
def test_interrupted_and_resumed_gives_the_same_table(
    tmp_path: Path, mixed_run: tuple[Path, Path, int, str]
) -> None:
    path, uninterrupted, _, _ = mixed_run
    out = tmp_path / "out"
    command = [*ftp_command(), "sweep", str(path), "--out", str(out), "--workers", "1", "-q"]
    process = subprocess.Popen(
        command, env=subprocess_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
    )
    deadline = time.monotonic() + 240
    while not completed_points(out) and time.monotonic() < deadline:
        assert process.poll() is None, process.stderr.read() if process.stderr else ""
        time.sleep(0.1)
    process.send_signal(signal.SIGINT)  # Ctrl-C, with one point done
    try:
        assert process.wait(timeout=60) == 130
    finally:
        process.kill()
    # (a point.json can also be the pending record of a write the interrupt cut short)
    done = completed_points(out)
    assert 1 <= done < 3
    code, stdout, _ = run_captured(["sweep", path, "--out", out, "--workers", 2, "-q"])
    assert code == 0
    assert stdout.startswith(f"{done} of 3 points already done\n")
    assert table(out) == table(uninterrupted)
    code, stdout, _ = run_captured(["sweep", path, "--out", out, "-q"])  # nothing left to do
    assert code == 0 and stdout.startswith("3 of 3 points already done\n")


@pytest.mark.slow  # Dask clusters started and stopped (make golden, CI)
def test_killed_worker_still_yields_every_point_once(tmp_path: Path) -> None:
    from distributed import Client, LocalCluster

    path = sweep_file(tmp_path, FOUR)
    out = tmp_path / "out"
    with (
        LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
        ) as cluster,
        Client(cluster) as client,
    ):
        command = [
            *ftp_command(),
            "sweep",
            str(path),
            "--out",
            str(out),
            "-q",
            "--scheduler",
            cluster.scheduler_address,
        ]
        process = subprocess.Popen(
            command, env=subprocess_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        killed = None
        deadline = time.monotonic() + 240
        while killed is None and time.monotonic() < deadline:
            busy = [w for w, keys in client.processing().items() if keys]
            if busy:  # a worker planning a point: kill it mid-point
                pid = client.run(os.getpid, workers=[busy[0]])[busy[0]]
                os.kill(pid, signal.SIGKILL)
                killed = pid
            time.sleep(0.05)
        assert killed is not None, "no point was ever running"
        stdout, stderr = process.communicate(timeout=300)
        assert process.returncode == 0, stderr
        assert killed not in client.run(os.getpid).values()  # the nanny restarted it
    rows = table(out)
    assert sorted(r["id"] for r in rows) == ["p000", "p001", "p002", "p003"]
    assert [r["fault_tolerant"] for r in rows] == ["true", "true", "false", "false"]
    assert len(list(out.glob("p*/point.json"))) == 4
    assert not list(out.glob("p*/.ftp-staging-*"))


@pytest.mark.parametrize(
    "vary",
    [
        '[[vary]]\nfield = "path.points.0"\nvalues = [[1.9, -0.5], [1.9, -0.4], [1.8, -0.5]]\n',
        '[[vary]]\nfield = "obstacles.0.radius"\nvalues = [0.1, 0.2, 0.3]\n',
        '[[vary]]\nfield = "obstacles.0.radius"\nvalues = [0.1, 0.2, 0.3]\n'
        '[[vary]]\nfield = "task.steps"\nvalues = [20]\n'
        '[[vary]]\nfield = "planner.spacing_deg"\nvalues = [4.0]\n',
    ],
    ids=["placement-scatter", "one-axis-bars", "three-axes-bars"],
)
def test_map_draws_every_layout(tmp_path: Path, vary: str) -> None:
    from ftp.study.maps import sweep_map
    from ftp.study.point import PointRow

    sweep = load_sweep(sweep_file(tmp_path, vary, fixed=""))
    points = sweep.points()
    rows = [
        PointRow(True, True, 1.0, "certificate"),
        PointRow(False, False, 0.8, "best_effort", ("joint1",)),
        PointRow(None, error="unreachable"),
    ][: len(points)]
    assert sweep_map(sweep, points, rows).startswith(b"\x89PNG")


@pytest.mark.slow  # Dask clusters started and stopped (make golden, CI)
def test_batch_on_the_engine_gives_the_sequential_table(tmp_path: Path) -> None:
    from conftest import ROBOTS

    text = (
        SHIPPED.read_text()
        .replace("../robots/planar3r.urdf", str(ROBOTS / "planar3r.urdf"))
        .replace("steps = 200", "steps = 20")
    ) + "[planner]\nspacing_deg = 4.0\n"
    (tmp_path / "wide.toml").write_text(text)
    (tmp_path / "narrow.toml").write_text(text.replace("[100, 150, 150]", "[100, 150, 40]"))
    tasks = [tmp_path / "wide.toml", tmp_path / "narrow.toml"]

    def batch_table(out: Path) -> list[dict[str, str]]:
        with (out / "batch.csv").open() as stream:
            rows = list(csv.DictReader(stream))
        for row in rows:
            del row["plan_s"], row["verify_s"]
        return rows

    code_one, _, _ = run_captured(["batch", *tasks, "--out", tmp_path / "one", "-q"])
    argv = ["batch", *tasks, "--out", tmp_path / "dask", "--workers", 2, "-q"]
    code_dask, _, _ = run_captured(argv)
    assert code_one == code_dask == 3  # narrow.toml has no fault-tolerant trajectory
    assert batch_table(tmp_path / "dask") == batch_table(tmp_path / "one")
    assert [r["fault_tolerant"] for r in batch_table(tmp_path / "dask")] == ["true", "false"]


def test_marks_are_placed_at_their_values(tmp_path: Path) -> None:
    """``[[mark]]``: parsed, placed on the cell grid by linear interpolation, drawn."""
    from ftp.study.maps import _position, sweep_map
    from ftp.study.point import PointRow

    vary = (
        '[[vary]]\nfield = "obstacles.0.center.0"\nlinspace = [0.70, 0.94, 4]\n'
        '[[vary]]\nfield = "obstacles.0.radius"\nvalues = [0.2, 0.1]\n'
        '[[mark]]\nlabel = "here"\nat = [0.8581, 0.15]\n'
    )
    sweep = load_sweep(sweep_file(tmp_path, vary))
    assert [(m.label, m.at) for m in sweep.marks] == [("here", (0.8581, 0.15))]
    assert _position(0.8581, sweep.axes[0].values) == pytest.approx(1 + 0.0781 / 0.08)
    assert _position(0.15, sweep.axes[1].values) == pytest.approx(0.5)  # unsorted values
    points = sweep.points()
    rows = [PointRow(True, True, 1.0, "certificate")] * len(points)
    assert sweep_map(sweep, points, rows).startswith(b"\x89PNG")
    bad = vary.replace("at = [0.8581, 0.15]", "at = [0.8581]")
    code, _, err = run_captured(["sweep", sweep_file(tmp_path, bad), "--out", tmp_path / "o"])
    assert code == 2 and "[mark.0.at]" in err and "2 finite number(s)" in err


def test_a_point_travels_with_its_robot_as_text(tmp_path: Path) -> None:
    """A worker needs no robot file: the point carries the robot as URDF text."""
    from ftp.model.task_robot import robot_text
    from ftp.study.point import plan_point

    urdf = tmp_path / "arm.urdf"
    urdf.write_bytes((ROOT / "robots" / "planar3r.urdf").read_bytes())
    text = SHIPPED.read_text().replace('"../robots/planar3r.urdf"', f'"{urdf.as_posix()}"')
    task_file = tmp_path / "task.toml"
    task_file.write_text(text.replace("steps = 200", "steps = 20"))
    task = ftp.load_task(task_file)
    task = replace(task, settings=task.settings.updated(spacing_deg=4.0))
    urdf_text = robot_text(task.robot)
    assert urdf_text == urdf.read_text()
    here = plan_point(task)
    urdf.unlink()  # as on a machine without the file
    with pytest.raises(ftp.FtpError):
        task.build_robot()
    there = plan_point(task, urdf_text)
    assert there.row.error == "" and there.row.fault_tolerant == here.row.fault_tolerant
    assert replace(there.row, plan_s=0.0) == replace(here.row, plan_s=0.0)


def test_a_sweep_from_before_found_is_read_and_resumed(tmp_path: Path) -> None:
    """Its point records and sweep.csv header said ``fault_tolerant`` for a candidate found."""
    from ftp.study.point import PointRow
    from ftp.study.run import COLUMNS, check_sweep_dir

    row = PointRow(True, False, 0.9, "certificate", (), 0.0, 1.0, 2.0)
    assert (row.found, row.certified, row.fault_tolerant) == (True, False, False)
    old = {("fault_tolerant" if k == "found" else k): v for k, v in row.record().items()}
    assert PointRow.from_record(old) == row == PointRow.from_record(row.record())
    with pytest.raises(ValueError):  # non-vacuity: a damaged record is still refused
        PointRow.from_record({**old, "fault_tolerant": "yes"})
    assert COLUMNS[:3] == ("found", "fault_tolerant", "certified")
    out = tmp_path / "old"
    out.mkdir()
    (out / "sweep.csv").write_text("id,x," + ",".join(COLUMNS[1:]) + "\n")
    check_sweep_dir(out)  # an ftp sweep: accepted
    (out / "sweep.csv").write_text("id,x,fault_tolerant,something_else\n")
    with pytest.raises(ftp.FtpError, match="not an ftp sweep"):
        check_sweep_dir(out)
