"""The plan: pick → place arrows, footprints at the new pose, the grasp, the summary text."""

from __future__ import annotations

import math

import numpy as np
import pytest
import viz_scene as sc

from ecgrasp.viz import entities as ent
from ecgrasp.viz.log_plan import (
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
    assert counts == {"moves": 1, "grasp": 1}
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
    assert counts == {"moves": 0, "grasp": 0}
    assert r.at_frame(ent.PLAN_MOVES, "Arrows3D:origins", 0) == []
    text = plan_summary_markdown(plan)
    assert "# Plan: infeasible" in text and "Reason: object 1 is too wide" in text
    assert "## Grasp" not in text
