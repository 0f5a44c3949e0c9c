"""``ftp arms``: the example-robot-data arms, their joints, tips and plannable task spaces.

The task spaces' dimensions are xy 2, xyz 3, axis 5, pose 6, and the planner
takes r = n - m in {1, 2}: a UR5 (n = 6) is plannable in axis only (r = 1),
a Panda (n = 7) in axis (r = 2) and pose (r = 1). Every tip listed for an
arm the planner takes builds that arm with the listed joint count.
"""

from __future__ import annotations

import json
import time

import pytest
from conftest import run_captured

from ftp.exceptions import FtpError
from ftp.model.catalog import example_arms
from ftp.model.example import example_arm

#: By hand, from the joint counts and the spaces' dimensions (xy 2, xyz 3, axis 5, pose 6).
EXPECTED = {
    "ur5": (6, [{"space": s, "r": r} for s, r in (("xy", 4), ("xyz", 3), ("axis", 1))]),
    "panda": (
        7,
        [{"space": s, "r": r} for s, r in (("xy", 5), ("xyz", 4), ("axis", 2), ("pose", 1))],
    ),
}


def test_arms_json_has_ur5_and_panda_with_their_joints_and_spaces() -> None:
    code, out, err = run_captured(["arms", "ur5", "panda", "anymal", "--json"])
    assert code == 0, err
    listing = json.loads(out)
    arms = {arm["model"]: arm for arm in listing["arms"]}
    assert set(arms) == {"ur5", "panda"}
    for name, (joints, spaces) in EXPECTED.items():
        assert arms[name]["joints"] == joints
        assert len(arms[name]["joint_names"]) == joints
        assert arms[name]["spaces"] == spaces
        assert arms[name]["taken"] is True and arms[name]["refused"] is None
    assert arms["ur5"]["tips"][0] == "tool0"  # the flange, as tasks/ur5_axis.toml uses it
    assert "panda_hand_tcp" in arms["panda"]["tips"]
    assert listing["skipped"] == {"anymal": "floating base"}  # a quadruped: not an arm


def test_every_listed_tip_builds_the_arm_with_its_joints() -> None:
    for arm in example_arms(["ur5", "panda"]).arms:
        for tip in arm.tips:
            built = example_arm(arm.model, tip)
            assert built.n == arm.joints
            assert tuple(built.joint_names) == arm.joint_names


def test_text_output_has_one_line_per_arm() -> None:
    code, out, _ = run_captured(["arms", "ur5", "panda", "baxter", "talos"])
    assert code == 0
    lines = out.splitlines()
    assert len(lines) == 5  # ur5, panda, baxter's two arms, the footer
    assert lines[0].split()[0] == "ur5"
    assert "plannable: xy (r = 4), xyz (r = 3), axis (r = 1)" in lines[0]
    assert lines[1].split()[0] == "panda"
    assert "plannable: xy (r = 5), xyz (r = 4), axis (r = 2), pose (r = 1)" in lines[1]
    assert [line.split()[0] for line in lines[2:4]] == ["baxter", "baxter"]
    assert "tips: left_gripper" in lines[2] and "tips: right_gripper" in lines[3]
    assert lines[4].startswith("(1 models skipped: not arms")  # talos: a humanoid


def test_the_full_listing() -> None:
    clock = time.perf_counter()
    catalog = example_arms()
    assert time.perf_counter() - clock < 60.0  # no meshes are read for the listing
    models = {arm.model for arm in catalog.arms}
    assert {"ur10", "baxter", "kinova", "ur5", "panda", "xarm7"} <= models
    baxter = [arm for arm in catalog.arms if arm.model == "baxter"]
    assert [arm.joints for arm in baxter] == [7, 7]  # its left and right arms
    assert all(arm.refused is None for arm in baxter)
    kinova = next(arm for arm in catalog.arms if arm.model == "kinova")
    assert kinova.refused is None and kinova.plannable  # continuous joints: revolute, no limits
    for humanoid_or_legs in ("talos", "anymal", "solo12", "g1"):
        assert catalog.skipped[humanoid_or_legs] == "floating base"
    assert "chains from the base" in catalog.skipped["allegro_right_hand"]  # a hand
    assert catalog.skipped["tiago"].startswith("branches:")  # a mobile manipulator
    assert not models & set(catalog.skipped)
    code, out, _ = run_captured(["arms"])
    assert code == 0
    lines = out.splitlines()
    assert len(lines) == len(catalog.arms) + 1
    assert lines[-1].startswith(f"({len(catalog.skipped)} models skipped")


def test_an_unknown_model_is_one_error_naming_the_valid_ones() -> None:
    with pytest.raises(FtpError, match=r"unknown example-robot-data model 'ur55' \(valid: .*ur5"):
        example_arms(["ur55"])
    code, _, err = run_captured(["arms", "ur55"])
    assert code == 2 and err.startswith("ftp: error: unknown example-robot-data model 'ur55'")
