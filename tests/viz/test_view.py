"""Everything into one recording: frame matching, the world frame, files, errors."""

from __future__ import annotations

import json

import numpy as np
import pytest
import viz_scene as sc
from viz_rrd import Recording

from ecgrasp.errors import ArtifactError
from ecgrasp.io.artifact import write_artifact
from ecgrasp.viz import entities as ent
from ecgrasp.viz.view import load_inputs, record, view_data, view_files


def _record(recorded, **kw):
    out = {}
    r = recorded(lambda rec: out.setdefault("s", record(rec, **kw)))
    return r, out["s"]


def test_log_detections_objects_and_plan_in_the_table_frame(recorded):
    r, s = _record(
        recorded,
        artifacts=[sc.detections_artifact(), sc.objects_artifact()],
        frames=sc.rgbd_frames(2),
        plan=sc.plan_dict(),
    )
    assert s.world_frame == "table"
    assert (s.frames, s.images, s.detections, s.objects, s.moves) == (2, 2, 4, 4, 1)
    assert s.warnings == []
    for e in (
        ent.COLOR,
        ent.DEPTH,
        ent.DETECTIONS,
        ent.SEGMENTATION,
        ent.OBJECT_POINTS,
        ent.OBJECT_BOXES,
        ent.OBJECT_ELLIPSES,
        ent.OBJECT_ENVELOPES,
        ent.TABLE_PLANE,
        ent.PLAN_MOVES,
        ent.PLAN_SUMMARY,
        "summary/detect",
        "summary/fit-ellipses",
    ):
        assert e in r.entities, e
    assert r.frames_of(ent.COLOR, "Image:buffer") == [0, 1]
    assert r.frames_of(ent.PLAN_MOVES, "Arrows3D:origins") == [1]  # the plan's source frame
    np.testing.assert_allclose(
        r.at_frame(ent.CAMERA, "Transform3D:translation", 1)[0], sc.camera_pose()[:3, 3], atol=1e-6
    )
    # points come from the label image and the log's depth: the box top at 8 cm
    pts = np.asarray(r.at_frame(ent.OBJECT_POINTS, "Points3D:positions", 0))
    assert s.object_points == 2 * len(pts) > 40
    np.testing.assert_allclose(pts[:, 2], sc.BOX_SIZE[2], atol=1e-4)


def test_segment_artifact_points_are_used_as_they_are(recorded):
    art = sc.objects_artifact(1)
    art.stage = "segment"
    pts = np.array([[0.1, 0.2, 0.03], [0.11, 0.2, 0.04]], np.float32)
    art.frames[0].arrays.update(points_table_m=pts, point_object_id=np.array([2, 2], np.int32))
    r, s = _record(recorded, artifacts=[art], frames=sc.rgbd_frames(1))
    np.testing.assert_allclose(r.at_frame(ent.OBJECT_POINTS, "Points3D:positions", 0), pts)
    assert r.at_frame(ent.OBJECT_POINTS, "Points3D:class_ids", 0) == [2, 2]
    assert s.objects == 0 and ent.OBJECT_BOXES not in r.entities  # boxes come from the fit


def test_world_is_the_base_with_extrinsics_and_the_camera_without(recorded):
    r, s = _record(recorded, frames=sc.rgbd_frames(2, with_extrinsics=True))
    assert s.world_frame == "base" and s.frames == 2
    np.testing.assert_allclose(
        r.at_frame(ent.CAMERA, "Transform3D:translation", 0)[0], sc.camera_pose()[:3, 3], atol=1e-6
    )
    r, s = _record(recorded, frames=sc.rgbd_frames(1))
    assert s.world_frame == "camera"
    np.testing.assert_allclose(r.at_frame(ent.CAMERA, "Transform3D:translation", 0)[0], 0.0)


def test_only_the_artifacts_frames_of_a_long_log_are_logged(recorded):
    det = sc.detections_artifact(3)
    det.frames = det.frames[1:2]
    r, s = _record(recorded, artifacts=[det], frames=sc.rgbd_frames(3))
    assert s.frames == 1 and r.frames_of(ent.COLOR, "Image:buffer") == [1]


def test_artifacts_from_another_log_are_reported(recorded):
    det = sc.detections_artifact(1)
    det.frames[0].log_time_ns += 5_000_000_000
    _, s = _record(recorded, artifacts=[det], frames=sc.rgbd_frames(1))
    assert len(s.warnings) == 1 and "differs from the log's" in s.warnings[0]


def test_fit_without_log_places_the_camera_from_the_artifact(recorded):
    r, s = _record(recorded, artifacts=[sc.objects_artifact(1)])
    assert s.images == 0 and s.objects == 2
    K = np.asarray(r.at_frame(ent.CAMERA, "Pinhole:image_from_camera", 0)[0]).reshape(3, 3).T
    np.testing.assert_allclose(K, sc.INTR.K, atol=1e-6)


def _files(tmp_path):
    det = write_artifact(tmp_path / "det.mcap", sc.detections_artifact())
    obj = write_artifact(tmp_path / "obj.npz", sc.objects_artifact())
    plan = tmp_path / "plan.json"
    plan.write_text(json.dumps(sc.plan_dict()))
    return det, obj, plan


def test_view_files_writes_one_recording(tmp_path):
    det, obj, plan = _files(tmp_path)
    out = view_files([plan, obj, det], rrd_path=tmp_path / "v.rrd")
    assert out["rrd"] == str(tmp_path / "v.rrd") and out["log"] is None
    assert (out["frames"], out["detections"], out["objects"], out["moves"]) == (2, 4, 4, 1)
    r = Recording(tmp_path / "v.rrd")
    assert {ent.DETECTIONS, ent.OBJECT_BOXES, ent.PLAN_MOVES} <= r.entities
    assert len(r.blueprints) == 1


def test_view_data_takes_artifacts_in_memory(tmp_path):
    out = view_data(
        artifacts=[sc.objects_artifact(1)], plan=sc.plan_dict(), rrd_path=tmp_path / "m.rrd"
    )
    assert out["objects"] == 2 and out["moves"] == 1


def test_missing_artifact(tmp_path):
    with pytest.raises(ArtifactError, match="does not exist"):
        load_inputs([tmp_path / "nope.mcap"])


def test_two_artifacts_of_one_stage(tmp_path):
    det, _, _ = _files(tmp_path)
    with pytest.raises(ArtifactError, match="two 'detect' artifacts given"):
        load_inputs([det, det])


def test_json_that_is_not_a_plan(tmp_path):
    p = tmp_path / "x.json"
    p.write_text('{"a": 1}')
    with pytest.raises(ArtifactError, match="is JSON but not an ecgrasp plan"):
        load_inputs([p])


def test_two_plans(tmp_path):
    _, _, plan = _files(tmp_path)
    with pytest.raises(ArtifactError, match="only one plan can be viewed at a time"):
        load_inputs([plan, plan])


def test_unreadable_plan(tmp_path):
    p = tmp_path / "bad.json"
    p.write_text("{not json")
    with pytest.raises(ArtifactError, match=r"plan .*bad\.json is not valid JSON"):
        load_inputs([p])


def test_nothing_to_view(tmp_path):
    with pytest.raises(ArtifactError, match="nothing to view"):
        view_files([], rrd_path=tmp_path / "n.rrd")
    assert not (tmp_path / "n.rrd").exists()
