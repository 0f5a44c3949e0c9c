"""Every value checked: finite numbers, bounded sizes, hostile files refused in one line."""

from __future__ import annotations

import csv
import tracemalloc
from dataclasses import replace
from pathlib import Path

import pytest
from conftest import ROOT, SHIPPED, run_captured, stderr_lines

import ftp
from ftp.planner.budget import Budget, estimate

BASE = SHIPPED.read_text().replace("../robots/", f"{(ROOT / 'robots').as_posix()}/")


def write(tmp_path: Path, text: str, name: str = "task.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_the_shipped_task_loads(tmp_path: Path) -> None:  # non-vacuity of the refusals below
    assert ftp.load_task(write(tmp_path, BASE)).steps == 200


@pytest.mark.parametrize(
    ("old", "new", "field"),
    [
        ("duration = 10.0", "duration = nan", "task.duration"),
        ("duration = 10.0", "duration = inf", "task.duration"),
        ("steps = 200", "steps = 200\nclearance = nan", "task.clearance"),
        ("radius = 0.2", "radius = 1e300", "obstacles[0].radius"),
        ("center = [0.7, 0.0, 0.0]", "center = [0.7, nan, 0.0]", "obstacles[0].center"),
        ("[1.9319, -0.5176],", "[1.9319, -inf],", "path.points"),
        ("lower = [-100,", "lower = [-1e400,", "limits.lower"),
        ("radius = 0.2", "radius = 100000000000000000000000000000", "obstacles[0].radius"),
    ],
)
def test_numbers_are_finite(tmp_path: Path, old: str, new: str, field: str) -> None:
    assert old in BASE
    with pytest.raises(ftp.TaskFileError) as info:
        ftp.load_task(write(tmp_path, BASE.replace(old, new, 1)))
    assert info.value.field == field and "task.toml" in str(info.value)
    assert "finite" in str(info.value) and "1e9" in str(info.value)


def test_settings_are_finite() -> None:
    with pytest.raises(ftp.InvalidSetting, match="position_tolerance"):
        ftp.ControllerSettings(position_tolerance=float("nan"))
    assert ftp.ControllerSettings(position_tolerance=1e-3).position_tolerance == 1e-3


@pytest.mark.parametrize(
    "extra",
    [
        "[planner]\nspacing_deg = 1e-6\n",
        "[planner]\nseeds = 1000000000\n",
        "[planner]\nsubsteps = 1000000000\n",
        "[controller]\nrate_hz = 1e9\n",
    ],
)
def test_sizes_over_the_budget_are_refused(tmp_path: Path, extra: str) -> None:
    task = write(tmp_path, BASE + extra)
    code, _, err = run_captured(["plan", task, "-q", "--out", tmp_path / "o"])
    assert code == 2 and len(stderr_lines(err)) == 1, err
    assert "over the budget" in err and extra.split("\n")[1].split(" ")[0] in err
    assert not (tmp_path / "o").exists()  # nothing written


@pytest.mark.parametrize("steps", ["10000000", str(2**63 - 1)])
def test_absurd_steps_are_refused_before_sampling(tmp_path: Path, steps: str) -> None:
    task = ftp.load_task(write(tmp_path, BASE.replace("steps = 200", f"steps = {steps}")))
    with pytest.raises(ftp.BudgetExceeded, match=f"steps = {steps}"):
        ftp.PlanningProblem.from_task(task)
    with pytest.raises(ftp.BudgetExceeded, match="memory"):  # the Python API's budget too
        ftp.PlanningProblem.from_task(replace(task, steps=200), budget=Budget(1e6))
    assert ftp.PlanningProblem.from_task(replace(task, steps=200)).steps == 200


def test_max_memory_option(tmp_path: Path) -> None:
    code, _, err = run_captured(["plan", SHIPPED, "--max-memory", "0.01", "--out", tmp_path / "o"])
    assert code == 2 and "over the budget of 10 MB" in err
    code, _, err = run_captured(["plan", SHIPPED, "--max-memory", "nan", "--out", tmp_path / "o"])
    assert code == 2 and "--max-memory" in err


def test_estimate_is_within_a_factor_of_the_measured_memory(tmp_path: Path) -> None:
    task = replace(ftp.load_task(SHIPPED), steps=12)
    problem = ftp.PlanningProblem.from_task(task)
    size = estimate(3, 2, 12, task.duration, task.settings, task.controller)
    tracemalloc.start()
    plan = ftp.solve(problem, refine=False)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    samples = max(sets.preimage.size for sets in plan.sets)
    assert samples <= size.samples_per_step <= 3 * samples
    certify = ftp.planner.budget.estimate(  # the plan's arrays only (no failure injection)
        3, 2, 12, task.duration, task.settings, replace(task.controller, rate_hz=1e-3)
    )
    assert peak / 4 <= certify.memory_bytes <= 4 * peak, (peak, certify.memory_bytes)


# -- structure of the file ----------------------------------------------------


def one_line_refusal(argv: list[object]) -> str:
    code, _, err = run_captured(["info", *argv])
    assert code == 2 and len(stderr_lines(err)) == 1 and "Traceback" not in err, err
    assert err.startswith("ftp: error: ")
    return err


def test_hostile_files(tmp_path: Path) -> None:
    nested = "x = " + "[" * 500 + "]" * 500
    deep = write(tmp_path, BASE.replace('name = "planar3r-paredis"', nested))
    assert "nested" in one_line_refusal([deep])
    raw = tmp_path / "latin1.toml"
    raw.write_bytes(BASE.encode() + b"\n# \xff\n")
    assert "not UTF-8" in one_line_refusal([raw])
    assert "directory" in one_line_refusal([tmp_path])
    assert "not found" in one_line_refusal([tmp_path / "missing.toml"])
    assert "cannot be read" in one_line_refusal([tmp_path / ("a" * 300 + ".toml")])
    one_line_refusal(["a\0b.toml"])
    control = write(tmp_path, BASE.replace('"planar3r-paredis"', '"bad\\u0007name"'))
    assert "[name]" in one_line_refusal([control])
    long = write(tmp_path, BASE.replace('"planar3r-paredis"', '"' + "x" * 100_000 + '"'))
    err = one_line_refusal([long])
    assert "[name]" in err and len(err) < 500
    robot = write(tmp_path, BASE.replace('urdf = "', 'urdf = "' + "d" * 300 + "/"))
    assert "[robot" in one_line_refusal([robot])
    code, out, _ = run_captured(["info", write(tmp_path, BASE)])  # the good case
    assert code == 0 and "planar3r-paredis" in out


def test_obstacles_are_limited(tmp_path: Path) -> None:
    sphere = '\n[[obstacles]]\nkind = "sphere"\ncenter = [5.0, 5.0, 0.0]\nradius = 0.001\n'
    ok = ftp.load_task(write(tmp_path, BASE + sphere * 999))
    assert len(ok.obstacles) == 1000
    with pytest.raises(ftp.TaskFileError, match="at most 1000"):
        ftp.load_task(write(tmp_path, BASE + sphere * 1000))


def test_batch_goes_on_past_hostile_files(tmp_path: Path) -> None:
    bad = write(tmp_path, BASE.replace("duration = 10.0", "duration = nan"), "nan.toml")
    deep = write(tmp_path, "x = " + "[" * 500 + "]" * 500, "deep.toml")
    huge = write(tmp_path, BASE.replace("steps = 200", "steps = 10000000"), "huge.toml")
    good = write(tmp_path, BASE, "good.toml")
    out = tmp_path / "out"
    argv = ["batch", bad, deep, huge, good, "--out", out, "-q", "--steps", "12"]
    code, _, err = run_captured([*argv, "--spacing-scale", "4"])
    rows = list(csv.DictReader(open(out / "batch.csv")))
    assert [r["file"] for r in rows] == [str(p) for p in (bad, deep, huge, good)]
    assert "task.duration" in rows[0]["error"] and "nested" in rows[1]["error"]
    assert rows[2]["error"] == ""  # --steps 12 caps it under the budget
    assert rows[3]["error"] == "" and rows[3]["fault_tolerant"] in ("true", "false")
    assert code == (4 if any(r["certified"] == "false" for r in rows) else 2), err


def test_the_cli_memory_default_is_the_planners() -> None:
    from ftp.cli.parser import DEFAULT_GB
    from ftp.planner.budget import DEFAULT_MAX_MEMORY_BYTES

    assert DEFAULT_GB * 1e9 == DEFAULT_MAX_MEMORY_BYTES
