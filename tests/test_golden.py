"""Golden verdicts: every shipped task, at its own settings, planned and certified (CI).

A verdict is a promise: a task the table calls ``certified`` must plan a
trajectory that passes failure injection at every planner step and between
the steps, and ``ftp verify`` must then exit 0 on the saved result directory;
a task the table calls ``none`` must have no fault-tolerant trajectory even at
the refined resolution, and its best-effort trajectory must tolerate, by
failure injection, the share the planner predicted (within 5 points), and no
baseline of ``ftp compare`` may tolerate more. A
change that flips a verdict fails here, and needs a test showing which
verdict is right before the table changes.

Marked ``golden``: ``make golden`` (and ``.ci/run``) runs it, the default
``make test`` does not.
"""

from __future__ import annotations

import json
import time
from dataclasses import replace
from pathlib import Path

import pytest
from conftest import TASKS, run_captured

import ftp
from ftp.pipeline import PlanOptions, build_problem, run
from ftp.results import save_plan
from ftp.study.compare import BEST_EFFORT, compare

#: The expected verdict of every shipped task, measured: ``certified``,
#: ``not certified`` (a trajectory was found and no repair round passed
#: failure injection: ``ftp plan`` exits 4) or ``none``.
GOLDEN: dict[str, str] = {
    "planar3r_paredis": "certified",
    "planar4r": "certified",
    "rmms_circle": "certified",
    # was "not certified" (3553 of 3592 at best, joint4 failing near t* = 4.5 s)
    # while the executor lagged the plan by 0.9 deg before a failure (eq. (8)'s
    # pull alone); with the plan's velocity fed forward it certifies in one
    # round, 3592 of 3592 (test_control: the executor tracks the plan)
    "rmms_circle_repeated": "certified",
    "rmms5_circle": "certified",
    "panda_pose": "certified",
    "xarm7_pose": "certified",
    "ur5_axis": "certified",
    "panda_axis": "certified",  # 7 joints on an axis task (r = 2); ~1 min (sampled)
    # a radial line: no posture tolerates an elbow (panda_joint4) failure over
    # its first 11.5 cm (the task file says why); the best effort is checked
    "panda_radial": "none",
    # position tasks (r = 3 and 4), the sampled method (tests/test_sampled.py)
    "ur5_xyz": "certified",
    "panda_xyz": "certified",
}


def test_the_table_covers_every_shipped_task() -> None:
    assert sorted(GOLDEN) == sorted(p.stem for p in TASKS.glob("*.toml"))


@pytest.mark.golden
@pytest.mark.parametrize("name", sorted(GOLDEN))
def test_shipped_task_verdict(name: str, tmp_path: Path) -> None:
    clock = time.perf_counter()
    plan = ftp.plan(ftp.load_task(TASKS / f"{name}.toml"), best_effort=True)
    verdict = plan.verdict  # fault tolerant (certified), a candidate not certified, or none
    assert plan.fault_tolerant == (verdict == "certified")
    certificate = plan.certificate
    rounds = [] if certificate is None else [r.summary() for r in certificate.rounds]
    print(f"{name}: {verdict} in {time.perf_counter() - clock:.1f} s, rounds {rounds}")
    assert verdict == GOLDEN[name], rounds
    if verdict == "certified":
        assert plan.check(plan.problem) == []  # in A at every step, on the path to 1e-6 m
        assert not plan.problem.robot.world.collisions(plan.trajectory).any()
        save_plan(plan, tmp_path / name, figures=False)
        code, _, err = run_captured(["verify", tmp_path / name, "-q", "--no-figures"])
        assert code == 0, err
        summary = json.loads((tmp_path / name / "verify.json").read_text())
        assert summary["all_tolerated"] is True
        velocity = summary["velocity"]  # the figures issue 26 asks for, in the CI log
        if velocity is not None:
            print(
                f"{name}: max |theta_dot| / limit {velocity['nominal']['max_ratio']:.3g} nominal,"
                f" {velocity['after_failure']['max_ratio']:.3g} after failure"
            )
    if verdict == "none":
        best = plan.best_effort
        assert best is not None and plan.check(plan.problem) == []
        save_plan(plan, tmp_path / name, figures=False)
        code, _, err = run_captured(["verify", tmp_path / name, "-q", "--no-figures"])
        assert code == 4, err  # some failure is not tolerated: there is no fault-tolerant one
        measured = json.loads((tmp_path / name / "verify.json").read_text())["tolerated_share"]
        predicted = best.predicted_tolerated
        print(f"{name}: best effort {measured['overall']:.3f} measured, {predicted:.3f} predicted")
        assert abs(measured["overall"] - best.predicted_tolerated) < 0.05
        # and no baseline of ftp compare does better (each judged the same way)
        results = compare(plan.problem, planned=plan)
        assert results[1].method == BEST_EFFORT
        shares = {r.method: round(r.tolerated_fraction, 4) for r in results[1:]}
        print(f"{name}: tolerated shares (ftp compare) {shares}")
        assert all(shares[BEST_EFFORT] >= share for share in shares.values())


#: The shipped tasks of redundancy two: the sampled method plans them by default
#: (test_shipped_task_verdict checks its verdicts), the exact mesh method stays
#: selectable (``[planner] method = "exact"``) and must give the same verdicts.
REDUNDANCY_TWO = ("planar4r", "rmms5_circle", "panda_axis")


@pytest.mark.golden
@pytest.mark.parametrize("name", REDUNDANCY_TWO)
def test_both_methods_agree_on_the_shipped_task(name: str) -> None:
    task = ftp.load_task(TASKS / f"{name}.toml")
    assert task.settings.method == "auto" and task.settings.method_for(2) == "sampled"
    clock = time.perf_counter()
    exact = ftp.plan(replace(task, settings=task.settings.updated(method="exact")))
    print(f"{name} (exact): {exact.verdict} in {time.perf_counter() - clock:.1f} s")
    assert exact.problem.robot.r == 2 and exact.method == "exact"
    # the default (sampled) method's verdict is the table's: test_shipped_task_verdict
    assert exact.verdict == GOLDEN[name]


@pytest.mark.golden
def test_both_methods_agree_on_the_planar_3r_task_at_40_steps(tmp_path: Path) -> None:
    # r = 1, where the exact polyline method is the default; the sampled method at
    # N = 60 certifies as well and its result passes `ftp verify`
    task = ftp.load_task(TASKS / "planar3r_paredis.toml")
    plans = {}
    for method in ("exact", "sampled"):
        settings = task.settings.updated(method=method, samples=60)
        plans[method] = run(
            build_problem(replace(task, settings=settings), PlanOptions(steps=40))
        ).plan
    assert {m: p.verdict for m, p in plans.items()} == {
        "exact": "certified",
        "sampled": "certified",
    }
    sampled = plans["sampled"]
    assert sampled.method == "sampled" and sampled.check(sampled.problem) == []
    save_plan(sampled, tmp_path / "sampled", figures=False)
    code, _, err = run_captured(["verify", tmp_path / "sampled", "-q", "--no-figures"])
    assert code == 0, err
    summary = json.loads((tmp_path / "sampled" / "summary.json").read_text())
    assert summary["method"] == "sampled" and summary["complete"] is False
