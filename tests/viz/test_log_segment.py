"""Segmentation: table plane, per-object points coloured by id, the instance label image."""

from __future__ import annotations

import numpy as np
import pytest
import viz_scene as sc

from ecgrasp.viz import entities as ent
from ecgrasp.viz.log_segment import (
    BOARD,
    MAX_POINTS,
    REJECTED,
    REJECTED_COLOR,
    log_board,
    log_instance_labels,
    log_object_classes,
    log_object_points,
    log_table,
    object_points_from_labels,
)
from ecgrasp.viz.recording import set_frame_time


def _at0(fn):
    def run(rec):
        set_frame_time(rec, index=0, log_time_ns=0)
        fn(rec)

    return run


def test_points_from_labels_lie_on_the_box_top_with_its_id():
    _, depth, labels = sc.render()
    pts, ids = object_points_from_labels(labels, depth, sc.INTR, sc.camera_pose())
    assert len(pts) == int((labels == 1).sum()) > 20
    assert set(ids.tolist()) == {1}
    np.testing.assert_allclose(pts[:, 2], sc.BOX_SIZE[2], atol=1e-5)
    c, s = np.cos(sc.BOX_YAW), np.sin(sc.BOX_YAW)
    d = pts[:, :2] - sc.BOX_CENTER
    u, v = c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]
    assert np.all(np.abs(u) <= sc.BOX_SIZE[0] / 2 + 1e-5)
    assert np.all(np.abs(v) <= sc.BOX_SIZE[1] / 2 + 1e-5)


def test_points_class_ids_and_the_object_context(recorded):
    _, depth, labels = sc.render()
    pts, ids = object_points_from_labels(labels, depth, sc.INTR, sc.camera_pose())

    def fn(rec):
        log_object_classes(rec, ids=[1, 2], labels=["cup", "unknown"])
        log_object_points(rec, pts, ids)
        log_instance_labels(rec, labels)

    r = recorded(_at0(fn))
    got = np.asarray(r.at_frame(ent.OBJECT_POINTS, "Points3D:positions", 0))
    np.testing.assert_allclose(got, pts, atol=1e-6)
    assert r.at_frame(ent.OBJECT_POINTS, "Points3D:class_ids", 0) == [1] * len(pts)
    (ctx,) = r.at_frame(ent.WORLD, "AnnotationContext:context", 0)
    names = {c["class_id"]: c["class_description"]["info"]["label"] for c in ctx}
    assert names == {0: "table / background", 1: "cup #1", 2: "unknown #2"}
    fmt = r.at_frame(ent.SEGMENTATION, "SegmentationImage:format", 0)[0]
    buf = np.frombuffer(
        bytes(r.at_frame(ent.SEGMENTATION, "SegmentationImage:buffer", 0)[0]), np.uint16
    )
    np.testing.assert_array_equal(buf.reshape(fmt["height"], fmt["width"]), labels)


def test_many_points_are_subsampled_evenly(recorded):
    n = MAX_POINTS + 1234
    pts = np.zeros((n, 3), np.float32)
    pts[:, 0] = np.arange(n)
    r = recorded(_at0(lambda rec: log_object_points(rec, pts, np.ones(n, np.int32))))
    got = np.asarray(r.at_frame(ent.OBJECT_POINTS, "Points3D:positions", 0))
    assert len(got) == MAX_POINTS
    assert got[0, 0] == 0 and got[-1, 0] == n - 1


def test_points_and_ids_must_have_the_same_length(recorded):
    with pytest.raises(ValueError, match="3 points but 2 object ids"):
        recorded(_at0(lambda rec: log_object_points(rec, np.zeros((3, 3)), np.ones(2))))


def test_labels_image_must_be_2d(recorded):
    with pytest.raises(ValueError, match=r"labels image must be \(H, W\)"):
        recorded(_at0(lambda rec: log_instance_labels(rec, np.zeros((4, 4, 2)))))


def test_table_plane_over_the_hull_and_the_workspace_outline(recorded):
    hull = np.array([[-0.5, -0.4], [0.6, -0.4], [0.6, 0.5], [-0.5, 0.5], [-0.6, 0.0]])
    ws = [-0.3, -0.2, 0.3, 0.25]
    r = recorded(_at0(lambda rec: log_table(rec, workspace_table_m=ws, hull_table_m=hull)))
    verts = np.asarray(r.at_frame(ent.TABLE_PLANE, "Mesh3D:vertex_positions", 0))
    np.testing.assert_allclose(verts[:, :2], hull, atol=1e-6)
    assert np.all(np.abs(verts[:, 2]) < 0.005)  # in the table plane
    assert len(r.at_frame(ent.TABLE_PLANE, "Mesh3D:triangle_indices", 0)) == len(hull) - 2
    (outline,) = r.at_frame(ent.WORKSPACE, "LineStrips3D:strips", 0)
    o = np.asarray(outline)
    assert (o[:, 0].min(), o[:, 1].min(), o[:, 0].max(), o[:, 1].max()) == pytest.approx(ws)


def test_a_polygon_workspace_is_drawn_as_its_outline(recorded):
    # the default workspace of a board turned in the table frame: its polygon, not its box
    poly = np.array([[0.0, -0.2], [0.3, 0.0], [0.1, 0.3], [-0.2, 0.1]])
    ws = [-0.2, -0.2, 0.3, 0.3]
    r = recorded(
        _at0(lambda rec: log_table(rec, workspace_table_m=ws, workspace_polygon_table_m=poly))
    )
    (outline,) = r.at_frame(ent.WORKSPACE, "LineStrips3D:strips", 0)
    o = np.asarray(outline)
    np.testing.assert_allclose(o[:, :2], np.vstack([poly, poly[:1]]), atol=1e-6)
    assert np.all(o[:, 2] == 0.0)


def test_table_plane_from_the_workspace_when_no_hull(recorded):
    ws = [-0.3, -0.2, 0.3, 0.25]
    r = recorded(_at0(lambda rec: log_table(rec, workspace_table_m=ws, margin_m=0.05)))
    verts = np.asarray(r.at_frame(ent.TABLE_PLANE, "Mesh3D:vertex_positions", 0))
    assert verts[:, 0].min() == pytest.approx(-0.35) and verts[:, 1].max() == pytest.approx(0.30)


def test_the_board_outline_and_the_rejected_clusters_with_their_reasons(recorded):
    outline = np.array([[0.0, 0.0], [0.5, 0.0], [0.5, 0.4], [0.0, 0.4]])
    pts = np.array([[0.1, 0.1, 0.12], [0.1, 0.12, 0.13], [0.6, 0.0, 0.05]], np.float32)
    ids = np.array([1, 1, 2])
    reasons = ["hanging: lowest point 12.0 cm above the table", "beyond the board's edge"]

    def fn(rec):
        log_board(
            rec,
            outline_table_m=outline,
            rejected_points_table_m=pts,
            rejected_point_ids=ids,
            rejected_reasons=reasons,
        )

    r = recorded(_at0(fn))
    (strip,) = r.at_frame(BOARD, "LineStrips3D:strips", 0)
    # closed, at z = 0 of the table frame
    np.testing.assert_allclose(np.asarray(strip)[:, :2], np.vstack([outline, outline[:1]]))
    np.testing.assert_allclose(np.asarray(strip)[:, 2], 0.0)
    got = np.asarray(r.at_frame(f"{REJECTED}/1", "Points3D:positions", 0))
    np.testing.assert_allclose(got, pts[:2])
    assert r.at_frame(f"{REJECTED}/2/reason", "Points3D:labels", 0) == [reasons[1]]
    (col,) = r.at_frame(f"{REJECTED}/1", "Points3D:colors", 0)
    rgba = int(col)
    assert ((rgba >> 24) & 255, (rgba >> 16) & 255, (rgba >> 8) & 255) == REJECTED_COLOR
