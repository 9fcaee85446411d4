"""The plan: pick → place arrows, footprints at the new pose, the grasp, the summary text."""

from __future__ import annotations

import math

import numpy as np
import pytest
import viz_scene as sc

from ecgrasp.viz import entities as ent
from ecgrasp.viz.colors import id_color
from ecgrasp.viz.log_plan import (
    FINGER_BOX_HEIGHT_M,
    GRASP_COLOR,
    GRASP_JAWS,
    PLACED_BOXES,
    PLACED_FOOTPRINTS,
    log_plan,
    plan_summary_markdown,
)
from ecgrasp.viz.recording import set_frame_time


def _record(recorded, plan):
    out = {}

    def fn(rec):
        set_frame_time(rec, index=0, log_time_ns=0)
        out["counts"] = log_plan(rec, plan)

    r = recorded(fn)
    return r, out["counts"]


def test_arrow_goes_from_pick_to_place(recorded):
    plan = sc.plan_dict()
    r, counts = _record(recorded, plan)
    assert counts == {"moves": 1, "grasp": 1, "pick_fingers": 0, "grasp_fingers": 0}
    (o,) = r.at_frame(ent.PLAN_MOVES, "Arrows3D:origins", 0)
    (v,) = r.at_frame(ent.PLAN_MOVES, "Arrows3D:vectors", 0)
    m = plan["moves"][0]
    np.testing.assert_allclose(o, m["pick"]["center_table_m"], atol=1e-6)
    np.testing.assert_allclose(np.add(o, v), m["place"]["center_table_m"], atol=1e-6)
    assert r.at_frame(ent.PLAN_MOVES, "Arrows3D:labels", 0) == ["1: cup #1"]


def test_footprint_at_the_new_pose(recorded):
    plan = sc.plan_dict()
    r, _ = _record(recorded, plan)
    ellipse, rect = (np.asarray(s) for s in r.at_frame(PLACED_FOOTPRINTS, "LineStrips3D:strips", 0))
    place = np.array(plan["moves"][0]["place"]["center_table_m"][:2])
    d = ellipse[:, :2] - place
    a, b = plan["objects"][0]["ellipse"]["semi_axes_m"]
    assert np.hypot(*d.T).max() == pytest.approx(a, abs=1e-6)
    assert np.hypot(*d.T).min() == pytest.approx(b, abs=1e-6)
    np.testing.assert_allclose(rect[:4, :2].mean(0), place, atol=1e-6)
    sides = np.hypot(*np.diff(rect[:, :2], axis=0).T)
    np.testing.assert_allclose(sorted(sides[:2]), sorted(sc.BOX_SIZE[:2]), atol=1e-6)
    (c,) = r.at_frame(PLACED_BOXES, "Boxes3D:centers", 0)
    np.testing.assert_allclose(c, [*place, sc.BOX_SIZE[2] / 2], atol=1e-6)


def test_grasp_jaws_span_the_grasp_width_across_the_major_axis(recorded):
    plan = sc.plan_dict()
    plan["grasp"]["yaw_rad"] = 0.4
    r, _ = _record(recorded, plan)
    ((p, q),) = r.at_frame(GRASP_JAWS, "LineStrips3D:strips", 0)
    d = np.subtract(q, p)
    assert np.linalg.norm(d) == pytest.approx(plan["grasp"]["grasp_width_m"], abs=1e-6)
    assert abs(d[0] * math.cos(0.4) + d[1] * math.sin(0.4)) < 1e-6  # perpendicular to yaw
    np.testing.assert_allclose(
        r.at_frame(ent.PLAN_GRASP, "Points3D:positions", 0)[0],
        plan["grasp"]["center_table_m"],
        atol=1e-6,
    )


def test_summary_text_names_status_target_moves_and_grasp(recorded):
    plan = sc.plan_dict()
    r, _ = _record(recorded, plan)
    (text,) = r.at_frame(ent.PLAN_SUMMARY, "TextDocument:text", 0)
    assert text.startswith("# Plan: ok")
    assert "Target: **unknown #2**" in text
    assert "| 1 | cup #1 | (+0.050, +0.020) | (+0.200, -0.100) |" in text
    assert "## Grasp" in text
    assert r.at_frame(ent.PLAN_SUMMARY, "TextDocument:media_type", 0) == ["text/markdown"]


def test_infeasible_plan_without_moves_or_grasp(recorded):
    plan = sc.plan_dict()
    plan.update(status="infeasible", moves=[], grasp=None, reason="object 1 is too wide")
    r, counts = _record(recorded, plan)
    assert counts == {"moves": 0, "grasp": 0, "pick_fingers": 0, "grasp_fingers": 0}
    assert r.at_frame(ent.PLAN_MOVES, "Arrows3D:origins", 0) == []
    text = plan_summary_markdown(plan)
    assert "# Plan: infeasible" in text and "Reason: object 1 is too wide" in text
    assert "## Grasp" not in text


@pytest.fixture(scope="module")
def gripper_plan():
    """A plan made by the planner in gripper mode: the ring layout, where one object must move."""
    from ecgrasp.place.objects_table import objects_table_from_scene
    from ecgrasp.place.planner import plan_placements
    from ecgrasp.simulate import named_layout

    scene = named_layout("ring")
    tab = objects_table_from_scene(scene)
    plan = plan_placements(
        tab, target=f"id:{scene.target_id}", workspace_table_m=scene.workspace_table_m
    )
    assert plan["status"] == "ok" and plan["interference"]["mode"] == "gripper"
    assert len(plan["moves"]) == 1
    return plan


def _no_boxes(r, entity):
    """``entity`` logged no boxes: only a flat clear, if anything."""
    rows = r.rows.get(entity, [])
    assert not any("Boxes3D:centers" in row.components for row in rows), entity
    assert all(row.components.get("Clear:is_recursive") == [False] for row in rows), entity


def _rgb(col):
    """An RGBA colour packed by Rerun (0xRRGGBBAA) as (r, g, b)."""
    return ((col >> 24) & 0xFF, (col >> 16) & 0xFF, (col >> 8) & 0xFF)


def test_gripper_plan_draws_the_target_hand_as_three_boxes(recorded, gripper_plan):
    r, counts = _record(recorded, gripper_plan)
    assert counts == {"moves": 1, "grasp": 1, "pick_fingers": 3, "grasp_fingers": 3}
    hand = gripper_plan["grasp"]["gripper"]
    fb = hand["finger_boxes"]
    centers = np.asarray(r.at_frame(ent.PLAN_GRASP_FINGERS, "Boxes3D:centers", 0))
    assert centers.shape == (3, 3)
    np.testing.assert_allclose(centers[:, :2], [b["center_table_m"] for b in fb], atol=1e-6)
    # A finite top: each box stands FINGER_BOX_HEIGHT_M tall from its prism's bottom.
    np.testing.assert_allclose(
        centers[:, 2], [b["z_min_m"] + FINGER_BOX_HEIGHT_M / 2 for b in fb], atol=1e-6
    )
    halves = np.asarray(r.at_frame(ent.PLAN_GRASP_FINGERS, "Boxes3D:half_sizes", 0))
    np.testing.assert_allclose(halves[:, :2], [np.divide(b["size_m"], 2) for b in fb], atol=1e-6)
    np.testing.assert_allclose(halves[:, 2], FINGER_BOX_HEIGHT_M / 2, atol=1e-6)
    (q,) = {
        tuple(np.round(v, 9)) for v in r.at_frame(ent.PLAN_GRASP_FINGERS, "Boxes3D:quaternions", 0)
    }
    assert 2 * math.atan2(q[2], q[3]) == pytest.approx(hand["yaw_rad"], abs=1e-6)
    assert r.at_frame(ent.PLAN_GRASP_FINGERS, "Boxes3D:labels", 0) == [
        "grasp: finger 1",
        "grasp: finger 2",
        "grasp: palm",
    ]
    cols = r.at_frame(ent.PLAN_GRASP_FINGERS, "Boxes3D:colors", 0)
    assert [_rgb(c) for c in cols] == [GRASP_COLOR] * 3


def test_gripper_plan_draws_each_pick_hand_in_the_objects_colour(recorded, gripper_plan):
    r, _ = _record(recorded, gripper_plan)
    (m,) = gripper_plan["moves"]
    fb = m["pick"]["grasp"]["finger_boxes"]
    centers = np.asarray(r.at_frame(ent.PLAN_PICK_FINGERS, "Boxes3D:centers", 0))
    assert centers.shape == (3, 3)
    np.testing.assert_allclose(centers[:, :2], [b["center_table_m"] for b in fb], atol=1e-6)
    # The pick hand closes on the moved object where it stands, not where it is set down.
    np.testing.assert_allclose(centers[2, :2], m["pick"]["center_table_m"][:2], atol=1e-6)
    step = m["step"]
    assert r.at_frame(ent.PLAN_PICK_FINGERS, "Boxes3D:labels", 0) == [
        f"pick {step}: finger 1",
        f"pick {step}: finger 2",
        f"pick {step}: palm",
    ]
    cols = r.at_frame(ent.PLAN_PICK_FINGERS, "Boxes3D:colors", 0)
    want = tuple(int(c) for c in id_color(m["object_id"]))[:3]
    assert [_rgb(c) for c in cols] == [want] * 3


def test_gripper_plan_jaws_lie_along_the_jaw_axis_opening_wide(recorded, gripper_plan):
    r, _ = _record(recorded, gripper_plan)
    hand = gripper_plan["grasp"]["gripper"]
    ((p, q),) = r.at_frame(GRASP_JAWS, "LineStrips3D:strips", 0)
    d = np.subtract(q, p)
    assert np.linalg.norm(d) == pytest.approx(hand["opening_m"], abs=1e-6)
    u = np.array([math.cos(hand["yaw_rad"]), math.sin(hand["yaw_rad"])])
    assert abs(d[0] * u[1] - d[1] * u[0]) < 1e-6  # parallel to u
    mid = np.add(p, q) / 2
    np.testing.assert_allclose(mid[:2], gripper_plan["grasp"]["center_table_m"][:2], atol=1e-6)
    assert mid[2] == pytest.approx(hand["z_tip_table_m"], abs=1e-6)


def test_gripper_plan_summary_says_the_rule_why_and_what_stays(gripper_plan):
    text = plan_summary_markdown(gripper_plan)
    assert "Interference rule: **gripper** (Dt 0.15 m)" in text
    (m,) = gripper_plan["moves"]
    assert "| grasp width (m) | why |" in text
    assert f"| {m['in_the_way']['reason']} |" in text
    left = gripper_plan["interference"]["left_within_dt"]
    assert f"## Left in place within Dt ({len(left)})" in text
    for o in left:
        assert f"#{o['object_id']}, " in text
    assert text.count(": not in the gripper's way") == len(left)
    assert "gripper: jaw axis" in text


def test_old_plan_without_grasp_records_draws_no_hand(recorded):
    plan = sc.plan_dict()
    assert "gripper" not in plan["grasp"] and "grasp" not in plan["moves"][0]["pick"]
    r, counts = _record(recorded, plan)
    assert counts["pick_fingers"] == 0 and counts["grasp_fingers"] == 0
    _no_boxes(r, ent.PLAN_GRASP_FINGERS)
    _no_boxes(r, ent.PLAN_PICK_FINGERS)
    text = plan_summary_markdown(plan)
    assert "Interference rule" not in text and "why" not in text
    assert "Left in place" not in text and "gripper:" not in text


def test_plan_without_moves_or_grasp_clears_the_hands(recorded, gripper_plan):
    plan = {**gripper_plan, "status": "infeasible", "moves": [], "grasp": None}
    r, counts = _record(recorded, plan)
    assert counts == {"moves": 0, "grasp": 0, "pick_fingers": 0, "grasp_fingers": 0}
    _no_boxes(r, ent.PLAN_GRASP_FINGERS)
    _no_boxes(r, ent.PLAN_PICK_FINGERS)
    assert r.rows[ent.PLAN_GRASP_FINGERS] and r.rows[ent.PLAN_PICK_FINGERS]
