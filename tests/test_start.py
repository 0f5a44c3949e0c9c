"""``[task] start``: the trajectory begins in the start posture's region of A at step 0.

On the shipped planar 3R task (r = 1, 60 steps for speed) step 0 has two
regions of A, of which one spans the path; on its first segment alone (an
open path) two regions span it. Region membership is checked independently
of :func:`ftp.planner.regions.find_regions`: by walking the step-0 polyline
from the start posture's nearest sample (nearest on the torus, in numpy) over
acceptable samples only, the self-motion at the first point that stays in A.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import tomllib
from conftest import SHIPPED, TASKS, document_copy, document_toml, run_captured

import ftp
from ftp.angles import wrap
from ftp.planner.regions import region_labels
from ftp.preimage import PreimagePolyline
from ftp.results import plan_files

STEPS = 60


def _document(segment: bool = False, start: Any = None) -> dict[str, Any]:
    document = tomllib.loads(SHIPPED.read_text())
    document["task"]["steps"] = STEPS
    if segment:  # the first segment alone, open
        document["path"]["points"] = document["path"]["points"][:2]
        document["path"]["closed"] = False
    if start is not None:
        document["task"]["start"] = start
    return document


def _task(document: dict[str, Any]) -> ftp.Task:
    return ftp.parse_task(document_copy(document), str(TASKS / "start.toml"), TASKS)


def _plan(segment: bool, start_deg: list[float] | None = None) -> ftp.Plan:
    return ftp.plan(_task(_document(segment, start_deg)), certified=False)


@pytest.fixture(scope="module")
def shipped() -> ftp.Plan:
    return _plan(False)


@pytest.fixture(scope="module")
def segment() -> ftp.Plan:
    return _plan(True)


def _nearest_sample(preimage: PreimagePolyline, q: np.ndarray) -> int:
    return int(np.argmin(np.linalg.norm(wrap(preimage.postures - q), axis=1)))


def _reachable(plan: ftp.Plan, q: np.ndarray) -> set[int]:
    """Samples of step 0 reached from ``q``'s nearest one along its component, staying in A."""
    preimage, acceptable = plan.sets[0].preimage, plan.sets[0].acceptable
    assert isinstance(preimage, PreimagePolyline)
    first = _nearest_sample(preimage, q)
    c = int(np.searchsorted(preimage.offsets, first, side="right") - 1)
    lo, hi = int(preimage.offsets[c]), int(preimage.offsets[c + 1])
    seen = {first} if acceptable[first] else set()
    for direction in (1, -1):
        i = first
        while seen:
            i += direction
            if not lo <= i < hi:
                if not preimage.closed[c]:
                    break
                i = lo if direction == 1 else hi - 1
            if not acceptable[i] or i in seen:
                break
            seen.add(i)
    return seen


def _middle_deg(plan: ftp.Plan, region: int) -> list[float]:
    r = plan.regions[0][region]
    q = plan.sets[0].preimage.postures[r.samples[r.size // 2]]
    return [float(a) for a in np.rad2deg(q)]


def _spanning(plan: ftp.Plan) -> list[int]:
    import networkx as nx

    last = plan.problem.steps - 1
    return [
        r.index
        for r in plan.regions[0]
        if any(
            plan.graph.nodes[v]["step"] == last for v in nx.descendants(plan.graph, (0, r.index))
        )
    ]


def test_the_shipped_step_0_has_several_regions_of_which_one_spans(shipped: ftp.Plan) -> None:
    assert shipped.found and len(shipped.regions[0]) >= 2
    assert len(_spanning(shipped)) == 1


def test_a_start_in_the_spanning_region_begins_the_trajectory_there(shipped: ftp.Plan) -> None:
    (region,) = _spanning(shipped)
    start = _middle_deg(shipped, region)
    plan = _plan(False, start)
    assert plan.found and plan.region_path is not None and plan.region_path[0] == (0, region)
    assert plan.start is not None and plan.start.region == region
    assert plan.check(plan.problem) == []
    first = plan.trajectory[0]  # type: ignore[index]
    reached = _reachable(plan, np.deg2rad(start))
    assert _nearest_sample(plan.sets[0].preimage, first) in reached  # type: ignore[arg-type]
    summary = json.loads(plan_files(plan, figures=False)["summary.json"])
    assert summary["start"] == {"posture_deg": pytest.approx(start), "region": region}
    assert shipped.summary()["start"] is None


def test_two_start_regions_give_two_first_postures(segment: ftp.Plan) -> None:
    regions = [i for i in _spanning(segment) if segment.regions[0][i].size >= 10]
    assert len(regions) >= 2
    firsts, reached = [], []
    for region in regions[:2]:
        start = _middle_deg(segment, region)
        plan = _plan(True, start)
        assert plan.found and plan.start is not None and plan.start.region == region
        first = plan.trajectory[0]  # type: ignore[index]
        reach = _reachable(plan, np.deg2rad(start))
        assert _nearest_sample(plan.sets[0].preimage, first) in reach  # type: ignore[arg-type]
        firsts.append(first)
        reached.append((plan, reach))
    assert np.linalg.norm(wrap(firsts[0] - firsts[1])) > np.deg2rad(20)
    # non-vacuity: the walk from one start does not reach the other start's first posture
    plan, reach = reached[0]
    assert _nearest_sample(plan.sets[0].preimage, firsts[1]) not in reach  # type: ignore[arg-type]


def test_a_start_whose_region_does_not_span_the_path_is_refused(shipped: ftp.Plan) -> None:
    (spanning,) = _spanning(shipped)
    other = next(r.index for r in shipped.regions[0] if r.index != spanning)
    with pytest.raises(ftp.TaskFileError) as info:
        _plan(False, _middle_deg(shipped, other))
    assert info.value.field == "task.start"
    message = str(info.value)
    assert f"no region sequence spans the path from the start posture's region {other}" in message
    assert f"region {spanning} (" in message and f"region {other} (" not in message


def test_a_start_in_an_intolerant_part_is_refused_naming_the_regions(shipped: ftp.Plan) -> None:
    sets = shipped.sets[0]
    status = sets.status()
    intolerant = np.flatnonzero(status == 1)  # in S, tolerant to some failures only
    labels = region_labels(sets.preimage.size, shipped.regions[0])
    assert np.all(labels[intolerant] == -1)
    # the middle of the intolerant samples: away from every region's edge
    sample = int(intolerant[len(intolerant) // 2])
    start = [float(a) for a in np.rad2deg(sets.preimage.postures[sample])]
    with pytest.raises(ftp.TaskFileError) as info:
        _plan(False, start)
    message = str(info.value)
    assert info.value.field == "task.start" and "in no tolerant region at step 0" in message
    names = [n for j, n in enumerate(shipped.joint_names) if not sets.tolerant[j, sample]]
    assert "does not tolerate the failure of " + ", ".join(names) in message
    for region in shipped.regions[0]:
        assert f"region {region.index} ({region.size} samples" in message


def _build(start: Any) -> ftp.PlanningProblem:
    return ftp.PlanningProblem.from_task(_task(_document(False, start)))


def test_a_start_off_the_first_point_is_refused_with_the_least_norm_motions_end(
    shipped: ftp.Plan,
) -> None:
    on = np.array(_middle_deg(shipped, 1))
    with pytest.raises(ftp.TaskFileError) as info:
        _build([float(a) for a in on + [5.0, -5.0, 5.0]])
    message = str(info.value)
    assert info.value.field == "task.start" and "not on the path's first point" in message
    found = re.search(r"ends at \[([^\]]+)\] deg", message)
    assert found is not None, message
    suggested = [float(x) for x in found.group(1).split(",")]
    problem = _build(suggested)  # accepted: on the first point (to the printed 0.01 deg)
    q = np.deg2rad(np.array(suggested))[None]
    error, _ = problem.kmap.error_and_jacobian(q, problem.targets[0], jacobian=False)
    assert np.linalg.norm(error) <= problem.controller.position_tolerance
    # within the tolerance is on it: the start posture itself
    assert _build(list(on)).task.start is not None


@pytest.mark.parametrize(
    ("start", "words"),
    [
        ([120.0, 0.0, 0.0], "outside the joint limits: joint1 at 120.00 deg"),
        ([0.0, 0.0], "needs one angle per joint [deg], 3 (joint1, joint2, joint3), got 2"),
    ],
)
def test_a_start_that_does_not_fit_the_robot_is_refused(start: list[float], words: str) -> None:
    with pytest.raises(ftp.TaskFileError) as info:
        _build(start)
    assert info.value.field == "task.start" and words in str(info.value)


@pytest.mark.parametrize("start", ["home", [], [1.0, float("nan"), 0.0], [[1.0, 2.0, 3.0]]])
def test_a_malformed_start_is_refused_when_read(start: Any) -> None:
    with pytest.raises(ftp.TaskFileError) as info:
        _task(_document(False, start))
    assert info.value.field == "task.start"


def test_an_unknown_task_key_lists_start() -> None:
    document = _document()
    document["task"]["strat"] = [0.0, 0.0, 0.0]
    with pytest.raises(ftp.TaskFileError) as info:
        _task(document)
    assert info.value.field == "task.strat" and "start" in (info.value.choices or [])


def test_ftp_info_checks_the_start_posture(tmp_path: Path, shipped: ftp.Plan) -> None:
    on = _middle_deg(shipped, 1)
    for start, code in ((on, 0), ([a + 10.0 for a in on], 2)):
        document = _document(False, start)
        document["robot"]["urdf"] = str((TASKS / document["robot"]["urdf"]).resolve())
        path = tmp_path / "start.toml"
        path.write_text(document_toml(document))
        got, out, err = run_captured(["info", path])
        assert got == code, err
        if code == 0:
            assert "start       [" in out and "(on the path's first point)" in out
        else:
            assert err.startswith("ftp: error: ") and len(err.strip().splitlines()) == 1
            assert "[task.start] not on the path's first point" in err
