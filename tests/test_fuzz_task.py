"""Fuzzing task files: every outcome is a Task (and a problem) or an FtpError, nothing else.

Mutated shipped tasks (keys dropped, values replaced by wrong types, NaN,
inf, huge, negative numbers, empty arrays, unicode, long strings, deep
nesting) and random tables go through ``load_task``,
``PlanningProblem.from_task`` and ``ftp info``. Outcomes are counted by class
and printed at the end of the module. ~200 examples by default; 2,000 with
``CI=true`` (the ``ci`` hypothesis profile).
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from collections import Counter
from pathlib import Path
from typing import Any

import pytest
import tomllib
from conftest import ROOT, TASKS, document_copy, document_paths, document_toml, run_captured
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

import ftp

settings.register_profile(
    "fuzz-ci", max_examples=2000, deadline=5000, suppress_health_check=list(HealthCheck)
)
settings.register_profile(
    "fuzz-default", max_examples=200, deadline=5000, suppress_health_check=list(HealthCheck)
)
PROFILE = settings.get_profile("fuzz-ci" if os.environ.get("CI") == "true" else "fuzz-default")

#: The fast shipped tasks (URDF robots): mutated and built into problems.
BASES = [TASKS / "planar3r_paredis.toml", TASKS / "planar4r.toml"]
OUTCOMES: Counter[str] = Counter()


def _absolute(document: dict[str, Any]) -> dict[str, Any]:
    robot = document.get("robot", {})
    if "urdf" in robot:
        robot["urdf"] = str((TASKS / robot["urdf"]).resolve())
    return document


DOCUMENTS = [_absolute(tomllib.loads(p.read_text())) for p in BASES]
# the keys no shipped task uses: velocity limits (one for all, one per joint), the shortest duration
DOCUMENTS.append({**DOCUMENTS[0], "limits": {**DOCUMENTS[0]["limits"], "velocity_deg_s": 90.0}})
DOCUMENTS.append(
    {
        **DOCUMENTS[1],
        "task": {**DOCUMENTS[1]["task"], "duration": "shortest"},
        "limits": {"velocity_deg_s": [90.0, 60.0, 45.0, 30.0]},
    }
)
#: The shipped task with a start posture on its first point ([task] start, in its A at step 0).
WITH_START = document_copy(DOCUMENTS[0])
WITH_START["task"]["start"] = [-53.969762, 19.620855, 93.145967]
DOCUMENTS.append(WITH_START)

HOSTILE = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1.0, 0, -(2**63), 2**63 - 1]),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.booleans(),
    st.text(max_size=20),
    st.just("x" * 10_000),
    st.just("\x00\x07é漢"),
    st.just([]),
    st.lists(st.floats(allow_nan=True), max_size=5),
    st.just({}),
    st.just([[[[[[[[[[[1.0]]]]]]]]]]]),
)


@st.composite
def mutated(draw: st.DrawFn) -> dict[str, Any]:
    """A shipped task with a few of its values dropped or replaced."""
    document = document_copy(draw(st.sampled_from(DOCUMENTS)))
    for _ in range(draw(st.integers(1, 3))):
        paths = list(document_paths(document))
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent = document
        for key in path[:-1]:
            parent = parent[key]
        if draw(st.booleans()) and isinstance(parent, dict):
            del parent[path[-1]]
        else:
            parent[path[-1]] = document_copy(draw(HOSTILE))  # st.just values are shared
    if draw(st.booleans()):
        table = draw(st.dictionaries(st.text(max_size=12), HOSTILE, max_size=3))
        document[draw(st.sampled_from(["task", "planner", "controller", "extra"]))] = document_copy(
            table
        )
    return document


RANDOM = st.recursive(
    HOSTILE, lambda inner: st.dictionaries(st.text(max_size=8), inner, max_size=4), max_leaves=12
)


def _outcome(document: dict[str, Any], base: Path) -> str:
    try:
        task = ftp.parse_task(document, str(base / "fuzz.toml"), base)
    except ftp.FtpError as exc:
        return f"{type(exc).__name__} (parse)"
    try:
        problem = ftp.PlanningProblem.from_task(task)
    except ftp.FtpError as exc:
        return f"{type(exc).__name__} (problem)"
    assert problem.steps == task.steps
    return "problem"


@settings(PROFILE)
@given(document=st.one_of(mutated(), st.dictionaries(st.text(max_size=8), RANDOM, max_size=5)))
def test_parse_and_build_raise_only_ftp_errors(document: dict[str, Any]) -> None:
    outcome = _outcome(document, TASKS)
    OUTCOMES[outcome] += 1
    event(outcome)


@settings(PROFILE, max_examples=max(PROFILE.max_examples // 10, 20))
@given(document=mutated(), extra=st.sampled_from(["", "\0", "\n[[[", "\xff"]))
def test_ftp_info_exits_0_or_2_in_one_line(
    tmp_path_factory: pytest.TempPathFactory, document: dict[str, Any], extra: str
) -> None:
    path = tmp_path_factory.mktemp("fuzz") / "task.toml"
    path.write_bytes(
        document_toml(document).encode("utf-8", "surrogatepass") + extra.encode("latin-1")
    )
    code, _, err = run_captured(["info", path])
    assert code in (0, 2), err
    if code == 2:
        assert len(err.strip().splitlines()) == 1 and err.startswith("ftp: error: "), err
    OUTCOMES[f"ftp info exit {code}"] += 1
    event(f"ftp info exit {code}")


@pytest.mark.parametrize("mutation", ["duration = nan", "x = " + "[" * 500 + "]" * 500, "\xff"])
def test_real_subprocess_refuses_in_one_line(tmp_path: Path, mutation: str) -> None:
    text = (TASKS / "planar3r_paredis.toml").read_text().replace("../robots/", f"{ROOT}/robots/")
    path = tmp_path / "task.toml"
    path.write_bytes(text.replace("duration = 10.0", mutation).encode("latin-1", "replace"))
    proc = subprocess.run(
        [sys.executable, "-m", "ftp.cli", "info", str(path)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    good = subprocess.run(
        [sys.executable, "-m", "ftp.cli", "info", str(TASKS / "planar3r_paredis.toml")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert good.returncode == 0, good.stderr


def teardown_module() -> None:
    """Print the outcomes by class (run with ``-s`` to see them)."""
    print("\nfuzz outcomes:", dict(sorted(OUTCOMES.items())))
