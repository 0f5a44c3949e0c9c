"""``ftp export``: the trajectory and recovery runs as files a robot stack reads (issue 26).

Every exported sample is checked against the path by Pinocchio's forward kinematics
called here; the file's postures at the step times against the planned ones; the
velocities against finite differences; the recovery file against ``plan.recovery``.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml
from conftest import run_captured, wrap

import ftp
from ftp.results import save_plan
from ftp.results.export import time_from_start


@pytest.fixture(scope="module")
def saved_dir(tmp_path_factory: pytest.TempPathFactory, rmms_plan: ftp.Plan) -> Path:
    out = tmp_path_factory.mktemp("export") / "rmms"
    save_plan(rmms_plan, out, figures=False)
    return out


def points_of(message: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Times (K,), positions (K, n), velocities (K, n) of a JointTrajectory document."""
    points = message["points"]
    stamps = [p["time_from_start"] for p in points]
    times = np.array([s["sec"] + 1e-9 * s["nanosec"] for s in stamps])
    return (
        times,
        np.array([p["positions"] for p in points]),
        np.array([p["velocities"] for p in points]),
    )


def path_error(plan: ftp.Plan, times: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """|tip - p(t)| at every sample (K,) [m], the tip by Pinocchio called here."""
    robot = plan.problem.robot
    model = robot.model
    data = model.createData()
    frame = model.getFrameId(robot.tip)
    tips = []
    for q in positions:
        pin.framesForwardKinematics(model, data, q)
        tips.append(data.oMf[frame].translation.copy())
    targets = np.asarray(plan.task.path.position(times))
    return np.linalg.norm(np.array(tips)[:, : targets.shape[1]] - targets, axis=1)


def test_export_json_tracks_the_path_through_the_planned_postures(
    saved_dir: Path, rmms_plan: ftp.Plan, tmp_path: Path
) -> None:
    out = tmp_path / "n.json"
    code, stdout, stderr = run_captured(["export", saved_dir, "--rate", "100", "--out", out])
    assert (code, stderr) == (0, "")
    message = json.loads(out.read_text())
    assert message["joint_names"] == rmms_plan.joint_names
    times, positions, velocities = points_of(message)
    assert times[0] == 0.0 and abs(times[-1] - rmms_plan.task.duration) < 1e-9
    assert np.all(np.diff(times) > 0) and np.diff(times).max() <= 0.01 + 1e-9
    error = path_error(rmms_plan, times, positions)
    assert error.max() < rmms_plan.task.controller.position_tolerance
    at = np.searchsorted(times, rmms_plan.times - 1e-9)
    assert np.abs(times[at] - rmms_plan.times).max() < 1e-9
    assert np.abs(wrap(positions[at] - rmms_plan.trajectory)).max() < 1e-9
    chord = np.diff(positions, axis=0) / np.diff(times)[:, None]
    trapezoid = 0.5 * (velocities[1:] + velocities[:-1])
    # the reference's velocity jumps at the steps (linear between planned postures), and the
    # sample at a step holds the velocity from the right: periods ending there are left out
    inside = ~np.isin(np.arange(1, len(times)), at)
    assert np.abs(chord - trapezoid)[inside].max() < 0.02 * np.abs(chord).max()
    assert "max |velocity| / URDF limit" in stdout
    # the RMMS URDF gives no velocity limit (the paper has none): within 1 rad/s, the
    # limit a task would typically set, and within the robot's own (inf: none)
    assert np.all(np.isinf(rmms_plan.problem.robot.velocity_limit))
    assert np.abs(velocities).max() <= 1.0
    # non-vacuity: a joint interpolation of the planned postures leaves the path
    linear = np.array([np.interp(times, rmms_plan.times, q) for q in rmms_plan.trajectory.T]).T
    assert path_error(rmms_plan, times, linear).max() > 1e-6


def test_export_after_failure_is_the_recovery_run(
    saved_dir: Path, rmms_plan: ftp.Plan, tmp_path: Path
) -> None:
    out = tmp_path / "r.yaml"
    argv = ["export", saved_dir, "--rate", "100", "--after-failure", "2@1.0", "--out", out]
    code, _, stderr = run_captured(argv)
    assert (code, stderr) == (0, "")
    times, positions, velocities = points_of(yaml.safe_load(out.read_text()))
    recovery = rmms_plan.recovery(1, 1.0, rmms_plan.task.controller.updated(rate_hz=100.0))
    assert recovery.completes
    assert np.array_equal(positions, recovery.postures)  # repr round-trips floats
    assert np.array_equal(velocities, recovery.velocities)
    after = times >= 1.0
    assert np.all(positions[after, 1] == positions[after][0, 1])
    assert np.all(velocities[after, 1] == 0.0) and np.any(velocities[after, 0] != 0.0)
    assert path_error(rmms_plan, times, positions).max() < recovery.tolerance


def test_export_csv_columns(saved_dir: Path, rmms_plan: ftp.Plan, tmp_path: Path) -> None:
    out = tmp_path / "n.csv"
    assert run_captured(["export", saved_dir, "--rate", "50", "--out", out])[0] == 0
    rows = list(csv.reader(out.read_text().splitlines()))
    names = rmms_plan.joint_names
    assert rows[0] == ["time_s", *[f"{n}_rad" for n in names], *[f"{n}_rad_s" for n in names]]
    values = np.array(rows[1:], dtype=float)
    assert values[0, 0] == 0.0 and values.shape[1] == 1 + 2 * len(names)


def test_export_refuses_bad_input_before_work(saved_dir: Path, tmp_path: Path) -> None:
    code, _, stderr = run_captured(["export", saved_dir, "--rate", "100", "--out", tmp_path])
    assert code == 2 and "is a directory" in stderr
    out = tmp_path / "x.json"
    code, _, stderr = run_captured(["export", saved_dir, "--rate", "0", "--out", out])
    assert code == 2 and "--rate" in stderr and not out.exists()
    argv = ["export", saved_dir, "--rate", "100", "--after-failure", "9@1", "--out", out]
    code, _, stderr = run_captured(argv)
    assert code == 2 and "unknown joint" in stderr and not out.exists()
    code, _, stderr = run_captured(["export", tmp_path / "none", "--rate", "9", "--out", out])
    assert code == 2 and stderr.startswith("ftp: error:") and not out.exists()


def test_time_from_start() -> None:
    assert time_from_start(1.25) == {"sec": 1, "nanosec": 250_000_000}
    assert time_from_start(2.9999999999) == {"sec": 3, "nanosec": 0}
