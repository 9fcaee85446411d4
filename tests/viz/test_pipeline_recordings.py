"""Recordings of real stage outputs: the sample scene through every stage, one real uois frame.

The .rrd is read back with Rerun's own reader and compared with the artifacts it was made from.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import shared_data
from viz_rrd import Recording

from ecgrasp.io.artifact import read_artifact
from ecgrasp.viz import entities as ent
from ecgrasp.viz.view import view_files

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "sample_data" / "experiment3.mcap"


@pytest.fixture(scope="module")
def sample_stages(tmp_path_factory):
    if not SAMPLE.exists():
        pytest.skip(f"{SAMPLE} is missing (make sample-data)")
    from ecgrasp.place.gripper import GripperParams
    from ecgrasp.place.planner import PlannerParams
    from ecgrasp.simulate import read_ground_truth
    from ecgrasp.stages.field import run_field
    from ecgrasp.stages.fit import run_fit
    from ecgrasp.stages.place import run_place
    from ecgrasp.stages.segment import run_segment

    d = tmp_path_factory.mktemp("sample")
    run_segment(SAMPLE, d / "seg.mcap", frames=[0, 1])
    run_fit(d / "seg.mcap", d / "obj.mcap")
    # No detector here: the target is the fitted object nearest the true one.
    gt = read_ground_truth(SAMPLE).scene
    target_xy = next(o.center_xy_table_m for o in gt.objects if o.id == gt.target_id)
    tab = read_artifact(d / "obj.mcap").frames[0].tables["objects"]
    k = int(np.argmin(np.hypot(*(tab["center_table_m"][:, :2] - target_xy).T)))
    target = f"id:{int(tab['id'][k])}"
    params = PlannerParams(interference="dt", gripper=GripperParams(max_opening_m=0.2))
    run_field(d / "obj.mcap", d / "field.mcap", target=target, params=params, frame_index=0)
    run_place(d / "obj.mcap", d / "plan.json", target=target, params=params, frame_index=0)
    out = view_files(
        [d / "seg.mcap", d / "obj.mcap", d / "field.mcap", d / "plan.json"], rrd_path=d / "s.rrd"
    )
    return d, out, Recording(d / "s.rrd")


def test_sample_scene_recording_has_every_stage(sample_stages):
    _, out, r = sample_stages
    assert out["log"] is not None and Path(out["log"]).name == "experiment3.mcap"  # found itself
    assert out["world_frame"] == "table" and out["frames"] == 2 and out["images"] == 2
    for e in (
        ent.COLOR,
        ent.DEPTH,
        ent.SEGMENTATION,
        ent.OBJECT_POINTS,
        ent.OBJECT_BOXES,
        ent.OBJECT_ELLIPSES,
        ent.TABLE_PLANE,
        ent.field_3d(1, "resultant"),
        ent.field_2d(1, "resultant"),
        ent.PLAN_SUMMARY,
        ent.BASE,
    ):
        assert e in r.entities, e
    assert len(r.blueprints) == 1


def test_sample_scene_ellipses_match_the_objects_artifact(sample_stages):
    d, _, r = sample_stages
    obj = read_artifact(d / "obj.mcap")
    for fr in obj.frames:
        tab = fr.tables["objects"]
        strips = r.at_frame(ent.OBJECT_ELLIPSES, "LineStrips3D:strips", fr.index)
        assert len(strips) == len(tab["id"]) >= 3
        for k, s in enumerate(strips):
            p = np.asarray(s)[:, :2] - tab["ellipse_center_m"][k]
            rad = np.hypot(*p.T)
            a, b = tab["ellipse_semi_axes_m"][k]
            assert rad.max() == pytest.approx(a, abs=2e-6) and rad.min() == pytest.approx(
                b, abs=2e-6
            )
        halves = np.asarray(r.at_frame(ent.OBJECT_BOXES, "Boxes3D:half_sizes", fr.index))
        np.testing.assert_allclose(halves, tab["size_m"] / 2, atol=1e-6)


def test_sample_scene_field_minimum_and_segmentation(sample_stages):
    d, _, r = sample_stages
    field = read_artifact(d / "field.mcap")
    for fr in field.frames:
        if fr.meta.get("minimum") is None:
            continue
        stage = fr.meta["plan_stage"]
        (p,) = r.at_frame(ent.field_3d(stage, "resultant") + "/minimum", "Points3D:positions", 0)
        np.testing.assert_allclose(p[:2], fr.meta["minimum"]["center_table_m"], atol=1e-6)
    seg = read_artifact(d / "seg.mcap").frames[0]
    fmt = r.at_frame(ent.SEGMENTATION, "SegmentationImage:format", 0)[0]
    lab = np.frombuffer(
        bytes(r.at_frame(ent.SEGMENTATION, "SegmentationImage:buffer", 0)[0]), np.uint16
    )
    np.testing.assert_array_equal(lab.reshape(fmt["height"], fmt["width"]), seg.arrays["labels"])
    ids = np.asarray(r.at_frame(ent.OBJECT_POINTS, "Points3D:class_ids", 0))
    np.testing.assert_array_equal(np.unique(ids), np.unique(seg.arrays["point_object_id"]))


def test_sample_scene_plan_arrows(sample_stages):
    d, out, r = sample_stages
    import json

    plan = json.loads((d / "plan.json").read_text())
    assert out["moves"] == len(plan["moves"]) >= 1
    origins = np.asarray(r.at_frame(ent.PLAN_MOVES, "Arrows3D:origins", 0))
    vectors = np.asarray(r.at_frame(ent.PLAN_MOVES, "Arrows3D:vectors", 0))
    for m, o, v in zip(plan["moves"], origins, vectors, strict=True):
        np.testing.assert_allclose(o + v, m["place"]["center_table_m"], atol=1e-6)


@pytest.mark.realdata
def test_real_uois_frame(tmp_path):
    from ecgrasp.stages.fit import run_fit
    from ecgrasp.stages.segment import run_segment

    run_segment(shared_data.ROS2_LOG, tmp_path / "seg.npz", frames=[0])
    run_fit(tmp_path / "seg.npz", tmp_path / "obj.npz")
    out = view_files(
        [tmp_path / "obj.npz"], log_path=shared_data.ROS2_LOG, rrd_path=tmp_path / "u.rrd"
    )
    assert out["world_frame"] == "table" and out["frames"] == 1 and out["images"] == 1
    r = Recording(tmp_path / "u.rrd")
    fmt = r.at_frame(ent.COLOR, "Image:format", 0)[0]
    assert (fmt["width"], fmt["height"]) == (640, 480)
    obj = read_artifact(tmp_path / "obj.npz").frames[0]
    n = len(obj.tables["objects"]["id"])
    assert n >= 3 and out["objects"] == n
    assert len(r.at_frame(ent.OBJECT_BOXES, "Boxes3D:centers", 0)) == n
    # the real depth, placed by the fitted table frame, puts the object points above the table
    pts = np.asarray(r.at_frame(ent.OBJECT_POINTS, "Points3D:positions", 0))
    assert len(pts) > 1000 and np.median(pts[:, 2]) > 0.01
