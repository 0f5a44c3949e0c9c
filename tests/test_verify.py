"""Failure injection (``ftp.verify`` and ``ftp verify DIR``) on the RMMS and planar plans.

The planned trajectories must tolerate every single-joint failure at every
planner step; the plain pseudo-inverse trajectory from a natural start posture
must not (that is what the planner is for); deliberately broken trajectories
must be caught, and the command line must report all of it with its exit codes.
"""

from __future__ import annotations

import json
import re
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from conftest import (
    ROOT,
    rewrite_result_file,
    run,
    run_captured,
    stderr_lines,
    trajectory_csv,
    wrap,
)

import ftp
from ftp.baselines import pseudo_inverse
from ftp.execution.control import Execution, Executor, Failure, JointReference
from ftp.execution.events import first_event
from ftp.execution.resolution import DampedLeastSquares, smallest_singular_values
from ftp.execution.verification import Verification, verify, verify_trajectory
from ftp.results import VERIFY_FILES, load_plan_arrays, save_plan

RMMS_TASK = ROOT / "tasks" / "rmms_circle.toml"
KINDS = {"tracking", "joint_limit", "collision", "singularity", "velocity"}
PNG = b"\x89PNG\r\n\x1a\n"


# --- fixtures -------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def rmms_verification(rmms_plan: ftp.Plan) -> Verification:
    return verify(rmms_plan)


@pytest.fixture(scope="module")
def pinv_start(rmms_task: ftp.Task, rmms_plan: ftp.Plan) -> np.ndarray:
    """The sample of Sigma(p(0)) within the limits nearest to the zero posture."""
    postures = rmms_plan.sets[0].preimage.postures
    robot = rmms_task.build_robot()
    inside = postures[robot.within_limits(postures)]
    return inside[np.argmin(np.linalg.norm(wrap(inside), axis=1))]


@pytest.fixture(scope="module")
def pinv_trajectory(rmms_task: ftp.Task, rmms_plan: ftp.Plan, pinv_start: np.ndarray) -> np.ndarray:
    return pseudo_inverse(rmms_plan.problem, pinv_start, rmms_plan.times)


@pytest.fixture(scope="module")
def pinv_verification(
    rmms_task: ftp.Task, rmms_plan: ftp.Plan, pinv_trajectory: np.ndarray
) -> Verification:
    return verify_trajectory(rmms_plan.problem, rmms_plan.times, pinv_trajectory)


@pytest.fixture(scope="module")
def saved_dir(tmp_path_factory: pytest.TempPathFactory, rmms_plan: ftp.Plan) -> Path:
    out = tmp_path_factory.mktemp("rmms") / "saved"
    save_plan(rmms_plan, out, figures=False)
    return out


@pytest.fixture(scope="module")
def verified_dir(
    tmp_path_factory: pytest.TempPathFactory, saved_dir: Path
) -> tuple[Path, int, str, str]:
    out = tmp_path_factory.mktemp("rmms") / "verified"
    shutil.copytree(saved_dir, out)
    code, stdout, stderr = run_captured(["verify", out, "-q"])
    return out, code, stdout, stderr


@pytest.fixture(scope="module")
def pinv_dir(
    tmp_path_factory: pytest.TempPathFactory, saved_dir: Path, pinv_trajectory: np.ndarray
) -> Path:
    # the CSV a controller would run, edited with its manifest entry: verify must run it
    out = tmp_path_factory.mktemp("rmms") / "pinv"
    shutil.copytree(saved_dir, out)
    arrays = load_plan_arrays(out)
    assert arrays["trajectory"].shape == pinv_trajectory.shape
    names = [str(n) for n in arrays["joint_names"]]
    rewrite_result_file(
        out, "trajectory.csv", trajectory_csv(arrays["times"], pinv_trajectory, names)
    )
    return out


# --- the planned trajectories ---------------------------------------------------------------
def test_rmms_plan_tolerates_every_failure(
    rmms_task: ftp.Task, rmms_plan: ftp.Plan, rmms_verification: Verification
) -> None:
    v = rmms_verification
    assert rmms_plan.fault_tolerant
    assert v.joint_names == ["joint1", "joint2", "joint3", "joint4"]
    np.testing.assert_array_equal(v.failure_times, rmms_plan.times)
    assert v.tolerated.shape == (4, 100)
    assert v.tolerated.all()
    assert v.events == {}
    assert v.nominal_event is None
    assert v.all_tolerated
    assert v.max_error < 1e-4
    assert v.max_position_error.max() < 1e-4
    assert v.rate_hz == 150.0 and v.tolerance == rmms_task.controller.position_tolerance
    np.testing.assert_allclose(v.error_curves.max(axis=2), v.max_position_error)


def test_rmms_verification_is_self_consistent(
    rmms_task: ftp.Task, rmms_plan: ftp.Plan, rmms_verification: Verification
) -> None:
    v = rmms_verification
    robot = rmms_task.build_robot()
    # the nominal record against Pinocchio's own forward kinematics
    tips = robot.tip_positions_world(v.nominal.postures[0])
    targets = np.asarray(rmms_task.path.position(v.times))
    np.testing.assert_allclose(
        np.linalg.norm(tips - targets, axis=1), v.nominal.position_error[0], atol=1e-12
    )
    assert v.nominal_error == pytest.approx(v.nominal.position_error[0].max())
    assert v.nominal_error < 1e-4
    # a failure changes nothing before its instant
    for f in (10, 50, 90):
        before = v.times < v.failure_times[f]
        for j in range(4):
            np.testing.assert_allclose(
                v.error_curves[j, f, before], v.nominal.position_error[0, before], atol=1e-15
            )
    assert v.reference is not None
    np.testing.assert_allclose(v.reference.at(0.0), rmms_plan.trajectory[0])


def test_summary_is_json_and_consistent(
    rmms_verification: Verification, pinv_verification: Verification
) -> None:
    for v in (rmms_verification, pinv_verification):
        summary = json.loads(json.dumps(v.summary(), allow_nan=False))
        per_joint = summary["per_joint"]
        assert list(per_joint) == v.joint_names
        assert sum(p["tolerated"] for p in per_joint.values()) == int(v.tolerated.sum())
        assert all(p["injected"] == len(v.failure_times) for p in per_joint.values())
        assert len(summary["not_tolerated"]) == int((~v.tolerated).sum()) == len(v.events)
        assert summary["all_tolerated"] is v.all_tolerated
        assert summary["max_position_error_m"] == pytest.approx(v.max_error)
        assert len(summary["failure_times"]) == len(v.failure_times)
        for entry in summary["not_tolerated"]:
            assert entry["joint"] in v.joint_names
            assert entry["first_event"]["kind"] in KINDS


def test_planar_plan_tolerates_every_failure(planar_plan: ftp.Plan) -> None:
    v = verify(planar_plan)
    assert v.tolerated.shape == (3, 200)
    assert v.all_tolerated, list(v.events.items())[:3]
    assert v.max_error < v.tolerance


# --- what the planner is there to beat ------------------------------------------------------
def test_pseudo_inverse_baseline_is_not_fault_tolerant(
    rmms_task: ftp.Task,
    pinv_start: np.ndarray,
    pinv_trajectory: np.ndarray,
    pinv_verification: Verification,
) -> None:
    robot = rmms_task.build_robot()
    # the start posture is a within-limits preimage of p(0), near zero
    np.testing.assert_allclose(
        robot.tip_position_world(pinv_start), rmms_task.path.position(0.0), atol=1e-6
    )
    assert robot.within_limits(pinv_start[None])[0]
    assert np.rad2deg(np.abs(wrap(pinv_start))).max() < 90.0
    np.testing.assert_allclose(pinv_trajectory[0], pinv_start, atol=1e-12)
    v = pinv_verification
    # the baseline does follow the path without failures...
    assert v.nominal_event is None
    assert v.nominal_error < 1e-4
    # ...but many single failures are not tolerated
    not_tolerated = int((~v.tolerated).sum())
    assert 20 <= not_tolerated <= 300
    assert not v.all_tolerated
    assert v.events and {e.kind for e in v.events.values()} <= KINDS
    for (j, f), event in v.events.items():
        assert not v.tolerated[j, f]
        assert event.time >= v.failure_times[f] - 1e-9
        assert event.detail


def test_planner_tolerant_sets_predict_the_simulation_of_an_unplanned_trajectory(
    rmms_plan: ftp.Plan, pinv_trajectory: np.ndarray, pinv_verification: Verification
) -> None:
    # The sweep's F_j (backward, sampled, interpolated) and the executor (forward,
    # 150 Hz) are independent computations of the same question: is a failure of
    # joint j at step k survived from this posture? On a trajectory the planner
    # did not choose, about a quarter of the answers are "no"; they must agree.
    predicted = np.zeros_like(pinv_verification.tolerated)
    for k, sets in enumerate(rmms_plan.sets):
        a, b, _, dist = sets.preimage.locate(wrap(pinv_trajectory[k : k + 1]))
        assert dist[0] < 1e-3
        predicted[:, k] = sets.tolerant[:, a[0]] & sets.tolerant[:, b[0]]
    simulated = pinv_verification.tolerated
    assert 0.1 < 1 - simulated.mean() < 0.5  # a real mix of verdicts
    assert (predicted == simulated).mean() >= 0.98


def test_broken_trajectory_beyond_a_joint_limit(rmms_plan: ftp.Plan) -> None:
    broken = rmms_plan.trajectory.copy()
    # joint2 ramps to far beyond its 165 deg limit (the executor feeds the
    # reference's velocity forward, so a ramp is followed, not a jump)
    ramp = np.linspace(broken[30, 1], np.deg2rad(200.0), 11)
    broken[30:41, 1] = ramp
    broken[40:60, 1] = np.deg2rad(200.0)
    v = verify_trajectory(
        rmms_plan.problem, rmms_plan.times, broken, failure_times=np.linspace(0, 5, 5)
    )
    assert v.nominal_event is not None
    assert v.nominal_event.kind == "joint_limit"
    assert "joint2" in v.nominal_event.detail
    assert rmms_plan.times[30] < v.nominal_event.time < rmms_plan.times[60]
    assert not v.all_tolerated
    assert (~v.tolerated).sum() > 0


def test_a_limit_event_names_the_joint_its_limit_and_the_excess(
    rmms_plan: ftp.Plan, rmms_limited_problem: ftp.PlanningProblem
) -> None:
    problem = rmms_plan.problem
    robot = problem.robot
    broken = rmms_plan.trajectory.copy()
    broken[30:41, 1] = np.linspace(broken[30, 1], np.deg2rad(200.0), 11)  # joint2 past 165 deg
    broken[40:60, 1] = np.deg2rad(200.0)
    v = verify_trajectory(problem, rmms_plan.times, broken, failure_times=np.array([0.0]))
    event = v.nominal_event
    assert event is not None and event.kind == "joint_limit"
    # and with a 1 rad/s velocity limit the same ramp first breaks that, on joint2
    limited = verify_trajectory(
        rmms_limited_problem, rmms_plan.times, broken, failure_times=np.array([0.0])
    ).nominal_event
    assert limited is not None and limited.kind == "velocity" and "joint2" in limited.detail
    # by hand: the first control instant where a joint of the nominal run is beyond a limit
    q = v.nominal.postures[0]
    beyond = (q > robot.upper) | (q < robot.lower)
    tick = int(np.argmax(beyond.any(axis=1)))
    assert beyond[tick].tolist() == [False, True, False, False]  # joint2 alone
    assert event.time == pytest.approx(v.times[tick])
    angle, limit = np.rad2deg(q[tick, 1]), np.rad2deg(robot.upper[1])
    assert limit == pytest.approx(165.0)
    named = re.fullmatch(r"joint2 ([\d.]+) deg > upper ([\d.]+) deg by ([\d.]+) deg", event.detail)
    assert named is not None, event.detail
    shown = [float(x) for x in named.groups()]
    decimals = len(named.group(3).split(".")[1])
    assert shown[0] == pytest.approx(angle, abs=0.6 * 10.0**-decimals)
    assert shown[1] == pytest.approx(limit, abs=0.6 * 10.0**-decimals)
    assert shown[2] == pytest.approx(angle - limit, abs=0.6 * 10.0**-decimals)
    assert shown[2] > 0.0  # the excess is shown, not rounded to nothing
    for other in ("joint1", "joint3", "joint4"):
        assert other not in event.detail


def test_limits_detail_names_every_joint_beyond_and_only_those() -> None:
    from ftp.execution.verification import limits_detail

    lower, upper = np.deg2rad([-90.0, -90.0, -45.0]), np.deg2rad([90.0, 90.0, 45.0])
    q = np.deg2rad([10.0, 91.3, -50.0])
    detail = limits_detail(q, lower, upper, ["a", "b", "c"])
    assert (
        detail == "b 91.3 deg > upper 90.0 deg by 1.3 deg; c -50.0 deg < lower -45.0 deg by 5.0 deg"
    )
    tiny = limits_detail(np.deg2rad([0.0, 90.004, 0.0]), lower, upper, ["a", "b", "c"])
    assert tiny == "b 90.0040 deg > upper 90.0000 deg by 0.0040 deg"
    assert limits_detail(np.zeros(3), lower, upper, ["a", "b", "c"]) == "no joint beyond its limits"


def test_broken_trajectory_off_the_path(rmms_task: ftp.Task, rmms_plan: ftp.Plan) -> None:
    shifted = rmms_plan.trajectory + np.array([0.0, 0.3, 0.0, 0.0])
    v = verify_trajectory(
        rmms_plan.problem, rmms_plan.times, shifted, failure_times=np.array([1.0, 3.0])
    )
    assert v.nominal_event is not None
    assert v.nominal_event.kind == "tracking" and v.nominal_event.time == 0.0
    assert v.nominal_error > 0.1
    assert not v.tolerated.any()
    assert {e.kind for e in v.events.values()} == {"tracking"}


def test_verify_bad_input(rmms_task: ftp.Task, rmms_plan: ftp.Plan, planar_task: ftp.Task) -> None:
    with pytest.raises(ftp.ShapeError):
        verify_trajectory(rmms_plan.problem, rmms_plan.times, rmms_plan.trajectory[:, :3])
    with pytest.raises(ftp.ShapeError):
        verify_trajectory(rmms_plan.problem, rmms_plan.times, rmms_plan.trajectory, np.array([]))

    with pytest.raises(ftp.FtpError, match="no fault-tolerant trajectory"):
        verify(replace(rmms_plan, trajectory=None))


def test_low_rate_does_not_pass_vacuously(
    rmms_task: ftp.Task, rmms_plan: ftp.Plan, pinv_trajectory: np.ndarray
) -> None:
    slow = rmms_task.controller.updated(rate_hz=0.1)
    try:
        v = verify_trajectory(rmms_plan.problem, rmms_plan.times, pinv_trajectory, controller=slow)
    except ftp.FtpError:
        return  # refusing such a rate is a fine answer
    assert v.times[-1] == pytest.approx(rmms_task.duration)
    assert not v.all_tolerated  # the same trajectory fails at 150 Hz


# --- the command line -----------------------------------------------------------------------
def test_cli_verify_planned_dir(verified_dir: tuple[Path, int, str, str]) -> None:
    out, code, stdout, stderr = verified_dir
    assert code == 0, stderr
    # by default at the certification's instants: each step and two between
    assert "1192 of 1192 injected failures tolerated (4 joints x 298 instants)" in stdout
    assert stderr == ""
    for name in VERIFY_FILES:
        assert (out / name).is_file(), name
    for name in VERIFY_FILES[1:]:
        assert (out / name).read_bytes()[:8] == PNG, name
    summary = json.loads((out / "verify.json").read_text())
    assert summary["all_tolerated"] is True
    assert summary["not_tolerated"] == []
    assert summary["max_position_error_m"] < 1e-4
    assert {name: p["tolerated"] for name, p in summary["per_joint"].items()} == {
        f"joint{j}": 298 for j in range(1, 5)
    }


def test_cli_verify_show(
    tmp_path: Path, saved_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "show"
    shutil.copytree(saved_dir, out)
    assert run(["verify", out, "--show", "joint4@2.5", "--instants", "3", "-q"]) == 0
    assert (out / "failure_joints.png").read_bytes()[:8] == PNG
    assert (out / "failure_velocities.png").read_bytes()[:8] == PNG
    assert (out / "failure_error.png").read_bytes()[:8] == PNG
    assert run(["verify", out, "--show", "2@0", "--instants", "2", "--no-figures", "-q"]) == 0
    captured = capsys.readouterr()
    assert captured.err == ""
    assert "12 of 12 injected failures tolerated" in captured.out
    assert "8 of 8 injected failures tolerated" in captured.out


@pytest.mark.parametrize("show", ["nojoint@1", "4@99", "joint4", "joint4@", "5@1", "0@1"])
def test_cli_verify_bad_show(
    saved_dir: Path, capsys: pytest.CaptureFixture[str], show: str
) -> None:
    assert run(["verify", saved_dir, "--show", show, "-q"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = stderr_lines(err)
    assert len(lines) == 1, err
    assert lines[0].startswith("ftp: error:") and "--show" in lines[0]
    assert not (saved_dir / "verify.json").exists()


def test_cli_verify_empty_dir(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert run(["verify", tmp_path, "-q"]) == 2
    assert run(["verify", tmp_path / "missing", "-q"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = stderr_lines(err)
    assert len(lines) == 2, err
    assert all(line.startswith("ftp: error:") for line in lines)


@pytest.mark.parametrize(
    ("option", "value"), [("--rate", "0"), ("--tolerance", "-1"), ("--instants", "0")]
)
def test_cli_verify_bad_option(
    saved_dir: Path, capsys: pytest.CaptureFixture[str], option: str, value: str
) -> None:
    assert run(["verify", saved_dir, option, value, "-q"]) == 2
    lines = stderr_lines(capsys.readouterr().err)
    assert len(lines) == 1 and lines[0].startswith("ftp: error:") and option in lines[0]


@pytest.mark.parametrize(
    ("option", "value"), [("--rate", "nan"), ("--rate", "inf"), ("--tolerance", "nan")]
)
def test_cli_verify_non_finite_option(
    tmp_path: Path, saved_dir: Path, capsys: pytest.CaptureFixture[str], option: str, value: str
) -> None:
    out = tmp_path / "copy"
    shutil.copytree(saved_dir, out)
    code = run(["verify", out, option, value, "--instants", "1", "--no-figures", "-q"])
    err = capsys.readouterr().err
    assert code == 2
    assert "Traceback" not in err
    lines = stderr_lines(err)
    assert len(lines) == 1 and lines[0].startswith("ftp: error:")


def test_cli_verify_pseudo_inverse_dir(
    pinv_dir: Path, pinv_verification: Verification, capsys: pytest.CaptureFixture[str]
) -> None:
    # at the 100 planner steps (evenly spaced), the fixture's instants
    assert run(["verify", pinv_dir, "--instants", "100", "--no-figures", "-q"]) == 4
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err
    failed = int((~pinv_verification.tolerated).sum())
    assert f"{400 - failed} of 400 injected failures tolerated" in captured.out
    lines = stderr_lines(captured.err)
    events = [line for line in lines if "failing at t* =" in line]
    assert 1 <= len(events) <= 10
    assert all(any(f": {kind}: " in line for kind in KINDS) for line in events)
    assert all(line.split()[0] in pinv_verification.joint_names for line in events)
    if failed > 10:
        assert f"... and {failed - 10} more" in lines[-1]
    summary = json.loads((pinv_dir / "verify.json").read_text())
    assert summary["all_tolerated"] is False
    assert len(summary["not_tolerated"]) == failed
    assert not (pinv_dir / "verify_errors.png").exists()


def test_replanning_removes_stale_verify_files(
    tmp_path: Path, verified_dir: tuple[Path, int, str, str], capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "replanned"
    shutil.copytree(verified_dir[0], out)
    assert all((out / name).is_file() for name in VERIFY_FILES)
    # a quick, coarse re-plan (it need not be fault tolerant: exit 0 or 3)
    code = run(
        ["plan", RMMS_TASK, "--out", out, "--steps", "10", "--spacing", "2", "--no-figures", "-q"]
    )
    assert code in (0, 3), capsys.readouterr().err
    assert not any((out / name).exists() for name in VERIFY_FILES)
    with np.load(out / "plan.npz", allow_pickle=False) as npz:
        assert len(npz["times"]) == 10


def test_save_plan_removes_stale_verify_files(tmp_path: Path, rmms_plan: ftp.Plan) -> None:
    for name in VERIFY_FILES:
        (tmp_path / name).write_bytes(b"old")
    save_plan(rmms_plan, tmp_path, figures=False)
    assert not any((tmp_path / name).exists() for name in VERIFY_FILES)
    assert (tmp_path / "plan.npz").is_file() and (tmp_path / "task.json").is_file()


@pytest.mark.slow
def test_cli_plan_then_verify_end_to_end(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "rmms"
    assert run(["plan", RMMS_TASK, "--out", out, "-q"]) == 0
    assert "fault_tolerant = true, found = true, certified = true" in capsys.readouterr().out
    assert run(["verify", out, "-q"]) == 0
    captured = capsys.readouterr()
    assert "1192 of 1192 injected failures tolerated" in captured.out
    assert all((out / name).is_file() for name in VERIFY_FILES)


# --- the executor's batched loop against a straightforward one ------------------------------
def straightforward_run(
    executor: Executor, reference: JointReference, failures: list[Failure | None]
) -> Execution:
    """Each run on its own, tick by tick: eq. (8) and every check at every tick.

    No run shares the nominal run's ticks and nothing is batched or deferred:
    the path, the reference, the law's velocity, the null-space term, the
    joint limits and coal's collisions are each called for one posture at
    one instant, as the executor's docstring states the loop.
    """
    robot, law, path = executor.robot, executor.resolution, executor.path
    times = executor.ticks(path.duration)
    n, position_dim = robot.n, robot.space.position_dim
    records: dict[str, list[list[object]]] = {k: [] for k in FIELDS}
    for failure in failures:
        row: dict[str, list[object]] = {k: [] for k in FIELDS}
        q = reference.at(0.0)[None, :]
        for tick, t in enumerate(times):
            mask = np.zeros((1, n), dtype=bool)
            if failure is not None and failure.locked(float(t)):
                mask[0, int(failure.joint)] = True
            err, jac = executor.kmap.error_and_jacobian(q, path.position(t))
            locked_jac = law.lock(jac, mask)
            row["postures"].append(q[0].copy())
            row["position_error"].append(np.linalg.norm(err[:, :position_dim], axis=1)[0])
            row["sigma_min"].append(smallest_singular_values(locked_jac)[0])
            row["within_limits"].append(robot.within_limits(q)[0])
            row["collision"].append(robot.world.collisions(q)[0])
            row["locked"].append(mask[0])
            if tick + 1 == len(times):
                break
            period = float(times[tick + 1] - t)
            qdot = law.velocity(
                jac, err, task_velocity=executor.task_velocity(float(t), period), locked=mask
            )
            qdot = qdot + executor.nullspace_term(
                locked_jac, q, mask, float(t), period, reference, None
            )
            q = q + period * qdot
        for k in FIELDS:
            records[k].append(row[k])
    arrays = {k: np.array(v) for k, v in records.items()}
    return Execution(times=times, rate_hz=executor.rate_hz, **arrays)


FIELDS = ("postures", "position_error", "sigma_min", "within_limits", "collision", "locked")


#: The records that are numbers (compared to 1e-12) and those that are booleans (exactly).
REAL_FIELDS = ("postures", "position_error", "sigma_min")
BOOLEAN_FIELDS = ("within_limits", "collision", "locked")
#: How far the compiled executor's records may be from the numpy loop's (summation orders).
COMPILED_TOLERANCE = 1e-12


def assert_records_close(got: Execution, expected: Execution, tolerance: float) -> None:
    """The real records within ``tolerance`` (absolute), the boolean ones equal."""
    for name in REAL_FIELDS:
        a, b = getattr(got, name), getattr(expected, name)
        assert a.shape == b.shape and a.dtype == b.dtype, name
        np.testing.assert_allclose(a, b, rtol=0.0, atol=tolerance, err_msg=name)
    for name in BOOLEAN_FIELDS:
        a, b = getattr(got, name), getattr(expected, name)
        assert a.dtype == b.dtype, name
        np.testing.assert_array_equal(a, b, err_msg=name)


def test_batched_executor_is_bit_identical_to_a_straightforward_loop(
    rmms_plan: ftp.Plan, pinv_trajectory: np.ndarray
) -> None:
    """The executor's batched numpy loop (the nominal run shared until a failure,
    the path and reference evaluated for all ticks at once, limits and
    collisions checked after the loop) gives every record, and so every
    verdict and event of a verification, bit for bit as each run simulated on
    its own; the compiled executor (what ``verify_trajectory`` runs) gives them
    to 1e-12, and exactly the same booleans, events and verdicts."""
    problem = rmms_plan.problem
    task, robot = problem.task, problem.robot
    law = DampedLeastSquares.from_settings(task.settings, task.controller)
    executor = Executor(robot, task.path, law, task.controller.rate_hz, compiled=False)
    reference = JointReference(rmms_plan.times, pinv_trajectory)
    instants = np.array([0.0, 1.3, 3.05])
    failures: list[Failure | None] = [None]
    failures += [Failure(j, float(t)) for j in range(robot.n) for t in instants]
    failures += [Failure(1, 1.0, recovery_time=2.5)]  # a temporary failure: back to the pull
    failures += [Failure(2, 0.0, recovery_time=0.4), Failure(3, task.duration + 1.0)]
    batched = executor.run(reference, failures)
    plain = straightforward_run(executor, reference, failures)
    for name in FIELDS:
        got, expected = getattr(batched, name), getattr(plain, name)
        assert got.dtype == expected.dtype, name
        np.testing.assert_array_equal(got, expected, err_msg=name)
    compiled = Executor(robot, task.path, law, task.controller.rate_hz).run(reference, failures)
    assert_records_close(compiled, plain, COMPILED_TOLERANCE)
    tolerance, floor = task.controller.position_tolerance, task.settings.sigma_min
    events = [first_event(batched, b, tolerance, floor, robot) for b in range(len(failures))]
    assert events == [first_event(plain, b, tolerance, floor, robot) for b in range(len(failures))]
    assert events == [
        first_event(compiled, b, tolerance, floor, robot) for b in range(len(failures))
    ]
    # and verify_trajectory's verdicts (the compiled executor's) are the straightforward runs'
    v = verify_trajectory(problem, rmms_plan.times, pinv_trajectory, failure_times=instants)
    assert v.nominal_event == events[0]
    expected_events = {divmod(b - 1, len(instants)): e for b, e in enumerate(events) if b and e}
    expected_events = {k: e for k, e in expected_events.items() if k[0] < robot.n}
    assert v.events == expected_events
    np.testing.assert_allclose(
        v.max_position_error,
        plain.max_position_error[1:-3].reshape(robot.n, len(instants)),
        rtol=0.0,
        atol=COMPILED_TOLERANCE,
    )
    np.testing.assert_allclose(v.nominal.postures, plain.postures[:1], rtol=0.0, atol=1e-12)
    # non-vacuity: runs fail (with events), leave the nominal run, a temporary
    # failure returns to the pull, a failure after the end is the nominal run;
    # and a one-ulp change is caught (bit for bit), a change of 2e-12 (to 1e-12)
    assert 0 < sum(e is not None for e in events[1:]) < len(failures) - 1
    late = batched.times > 4.0
    assert np.abs(batched.postures[1:-1, late] - batched.postures[0, late]).max() > 1e-3
    assert batched.locked[-3].any() and not batched.locked[-3, -1].any()
    assert not batched.locked[-1].any()
    np.testing.assert_array_equal(compiled.postures[-1], compiled.postures[0])
    assert np.abs(compiled.postures - batched.postures).max() > 0.0  # (not the numpy loop)
    nudged = batched.postures.copy()
    nudged[5, -1, 2] = np.nextafter(nudged[5, -1, 2], np.inf)
    with pytest.raises(AssertionError):
        np.testing.assert_array_equal(nudged, plain.postures)
    moved = compiled.postures.copy()
    moved[5, -1, 2] += 2 * COMPILED_TOLERANCE
    with pytest.raises(AssertionError):
        assert_records_close(replace(compiled, postures=moved), plain, COMPILED_TOLERANCE)


@pytest.mark.parametrize(
    ("name", "space"), [("xarm7_pose", "pose"), ("panda_axis", "axis"), ("planar4r", "xy")]
)
def test_compiled_executor_follows_the_numpy_loop(name: str, space: str) -> None:
    """On a 7-joint pose task, a 7-joint tool-axis task and a planar position
    task, the compiled executor gives the numpy loop's records to 1e-12 and
    exactly its booleans and events: failures at t = 0, mid-path, at the last
    tick, temporary ones (one from t = 0) and one after the end, with and
    without the pull onto a reference."""
    task = replace(ftp.load_task(ROOT / "tasks" / f"{name}.toml"), steps=4)
    problem = ftp.PlanningProblem.from_task(task)
    robot, duration = problem.robot, task.duration
    assert robot.space.name == space and robot.space.kernel_kind is not None
    plan = ftp.solve(problem)
    # the least-norm run from the plan's start, then a reference pulling off it
    start = plan.trajectory[0]
    least_norm = pseudo_inverse(problem, start, plan.times)
    reference = JointReference(plan.times, plan.trajectory)
    law = DampedLeastSquares.from_settings(task.settings, task.controller)
    failures: list[Failure | None] = [None]
    failures += [Failure(j, t) for j in range(robot.n) for t in (0.0, 0.37 * duration, duration)]
    failures += [Failure(1, 0.2 * duration, 0.6 * duration), Failure(0, 0.0, 0.1 * duration)]
    failures += [Failure(robot.n - 1, duration + 1.0)]
    tolerance, floor = task.controller.position_tolerance, task.settings.sigma_min
    for followed in (reference, None):
        runs = {}
        for compiled in (True, False):
            executor = Executor(robot, task.path, law, task.controller.rate_hz, compiled=compiled)
            runs[compiled] = executor.run(followed, failures, start=start)
        assert_records_close(runs[True], runs[False], COMPILED_TOLERANCE)
        events = [
            first_event(runs[False], b, tolerance, floor, robot) for b in range(len(failures))
        ]
        assert events == [
            first_event(runs[True], b, tolerance, floor, robot) for b in range(len(failures))
        ]
        # non-vacuity: the failures move the arm off the nominal run; one
        # after the end is the nominal run; a change of 2e-12 is caught
        assert np.abs(runs[True].postures[1:-1] - runs[True].postures[0]).max() > 1e-3
        np.testing.assert_array_equal(runs[True].postures[-1], runs[True].postures[0])
        moved = runs[True].sigma_min.copy()
        moved[-3, -1] += 2 * COMPILED_TOLERANCE
        with pytest.raises(AssertionError):
            assert_records_close(
                replace(runs[True], sigma_min=moved), runs[False], COMPILED_TOLERANCE
            )
    # without a reference the nominal run is the least-norm trajectory
    np.testing.assert_allclose(
        JointReference(runs[True].times, runs[True].postures[0]).at(plan.times),
        least_norm,
        rtol=0.0,
        atol=COMPILED_TOLERANCE,
    )
