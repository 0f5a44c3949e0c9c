"""``ftp batch``: many tasks planned and verified headless, one table, a CI-gating exit code."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest
from conftest import ROOT

from ftp.cli import main
from ftp.study.batch import COLUMNS, expand_task_paths

SHIPPED = sorted((ROOT / "tasks").glob("*.toml"))


@pytest.fixture(scope="module")
def shipped_batch(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, list[dict[str, str]]]:
    out = tmp_path_factory.mktemp("batch")
    code = main(
        ["batch", str(ROOT / "tasks" / "*.toml"), "--out", str(out), "--steps", "20", "-q"]
        + ["--spacing-scale", "2"]
    )
    with open(out / "batch.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert (out / "batch.md").read_text().startswith("| task |")
    return code, rows


@pytest.mark.slow  # every shipped task planned and certified: minutes (make golden, CI)
def test_batch_covers_every_shipped_task(shipped_batch: tuple[int, list[dict[str, str]]]) -> None:
    _, rows = shipped_batch
    assert [Path(r["file"]).name for r in rows] == [p.name for p in SHIPPED]
    assert list(rows[0]) == list(COLUMNS)
    for row in rows:  # each row names its result folder; CSV booleans as in Markdown
        assert row["dir"] == Path(row["file"]).stem
        assert row["found"] in ("true", "false", "")
        # fault tolerant means found and certified; "" (an error) stays ""
        found, certified = row["found"] == "true", row["certified"] == "true"
        expected = "" if row["found"] == "" else str(found and certified).lower()
        assert row["fault_tolerant"] == expected, row
    assert all((r["error"] == "") == (r["found"] != "false") for r in rows)


@pytest.mark.slow
def test_batch_exit_code_gates_on_verification(
    shipped_batch: tuple[int, list[dict[str, str]]],
) -> None:
    code, rows = shipped_batch
    planned = [r for r in rows if r["found"] == "true"]
    failed = [r for r in planned if int(r["tolerated"]) < int(r["injected"])]
    uncertified = [r for r in planned if r["certified"] != "true"]
    no_plan = [r for r in rows if r["found"] == "false"]
    assert code == (4 if failed or uncertified else 3 if no_plan else 0)
    # a quick, coarse CI run never reports a false claim: every trajectory it
    # plans is certified (and then passes its verification), or it says none
    assert code in (0, 3) and not failed and not uncertified, (failed, uncertified)
    assert all(r["certified"] == "" for r in no_plan)
    for row in planned:  # every planned trajectory was verified
        assert int(row["injected"]) > 0
        assert 0.0 <= float(row["tolerated_fraction"]) <= 1.0
    (rmms,) = [r for r in rows if r["task"] == "rmms-circle"]
    # verified at the certification's instants: 4 joints x (19 x 3 + 1) for 20 steps
    assert rmms["fault_tolerant"] == "true" and rmms["tolerated"] == rmms["injected"] == "232"


def test_batch_reports_a_bad_task_file_as_a_row(tmp_path: Path) -> None:
    bad = tmp_path / "broken.toml"
    bad.write_text('name = "broken"\n[robot]\nurdf = "nowhere.urdf"\ntip = "tip"\n')
    out = tmp_path / "out"
    code = main(
        ["batch", str(bad), str(ROOT / "tasks" / "rmms_circle.toml"), "--out", str(out), "-q"]
        + ["--steps", "20", "--spacing-scale", "2"]
    )
    assert code == 2
    rows = list(csv.DictReader(open(out / "batch.csv")))
    assert rows[0]["task"] == "broken" and "robot.urdf" in rows[0]["error"]
    assert rows[1]["task"] == "rmms-circle" and rows[1]["tolerated"] == rows[1]["injected"]


def test_batch_bad_arguments(tmp_path: Path) -> None:
    assert main(["batch", str(tmp_path / "*.toml"), "--out", str(tmp_path)]) == 2
    args = ["batch", str(SHIPPED[0]), "--out", str(tmp_path)]
    assert main([*args, "--steps", "2"]) == 2
    assert main([*args, "--spacing-scale", "0"]) == 2
    assert main([*args, "--spacing-scale", "nan"]) == 2


def test_expand_task_paths_keeps_order_and_drops_repeats() -> None:
    first = str(ROOT / "tasks" / "rmms_circle.toml")
    paths = expand_task_paths([first, str(ROOT / "tasks" / "rmms_*.toml")])
    assert paths[0] == Path(first)
    assert len(paths) == len(set(paths))
