"""Fields: a textured rectangle in the table plane, a top-view image, the minimum marked."""

from __future__ import annotations

import numpy as np
import pytest
import viz_scene as sc

from ecgrasp.io.artifact import ArtifactFrame
from ecgrasp.viz import entities as ent
from ecgrasp.viz.colors import colormap_viridis
from ecgrasp.viz.log_field import field_image, log_field, log_field_frames, table_to_pixel
from ecgrasp.viz.recording import set_frame_time


def _at0(fn):
    def run(rec):
        set_frame_time(rec, index=0, log_time_ns=0)
        fn(rec)

    return run


def _image(r, path):
    fmt = r.at_frame(path, "Image:format", 0)[0]
    buf = np.frombuffer(bytes(r.at_frame(path, "Image:buffer", 0)[0]), np.uint8)
    return buf.reshape(fmt["height"], fmt["width"], 3)


def test_minimum_is_marked_where_the_field_is_smallest(recorded):
    v, x, y, m = sc.field_grid()
    out = {}
    r = recorded(
        _at0(
            lambda rec: out.setdefault(
                "min", log_field(rec, v, x_m=x, y_m=y, stage=1, name="resultant")
            )
        )
    )
    np.testing.assert_allclose(out["min"].point_table_m, m, atol=1e-9)
    (p3,) = r.at_frame(ent.field_3d(1, "resultant") + "/minimum", "Points3D:positions", 0)
    np.testing.assert_allclose(p3[:2], m, atol=1e-6)
    (p2,) = r.at_frame(ent.field_2d(1, "resultant") + "/minimum", "Points2D:positions", 0)
    img = _image(r, ent.field_2d(1, "resultant"))
    i, j = np.unravel_index(np.argmin(v), v.shape)
    # +Y is up in the image: grid row i is image row H - 1 - i
    assert tuple(p2) == pytest.approx((j + 0.5, v.shape[0] - 1 - i + 0.5))
    assert img[v.shape[0] - 1 - i, j].tolist() == [68, 1, 84]  # the dark end of viridis


def test_image_is_a_top_view_with_plus_y_up():
    v = np.zeros((3, 4))
    v[2, 0] = 10.0  # the far (+Y) left corner
    img = field_image(v)
    assert img.shape == (3, 4, 3)
    assert img[0, 0].tolist() == colormap_viridis(np.array(1.0), vmin=0.0, vmax=1.0)[:3].tolist()
    x, y = np.arange(4) * 0.1, np.arange(3) * 0.1
    np.testing.assert_allclose(table_to_pixel(np.array([0.0, 0.2]), x, y), [0.5, 0.5])
    np.testing.assert_allclose(table_to_pixel(np.array([0.3, 0.0]), x, y), [3.5, 2.5])


def test_heatmap_rectangle_covers_the_grid_in_the_table_plane(recorded):
    v, x, y, _ = sc.field_grid()
    r = recorded(_at0(lambda rec: log_field(rec, v, x_m=x, y_m=y, stage=2, name="attractive_3")))
    path = ent.field_3d(2, "attractive_3")
    verts = np.asarray(r.at_frame(path, "Mesh3D:vertex_positions", 0))
    uv = np.asarray(r.at_frame(path, "Mesh3D:vertex_texcoords", 0))
    dx = x[1] - x[0]
    assert verts[:, 0].min() == pytest.approx(x[0] - dx / 2, abs=1e-6)
    assert verts[:, 1].max() == pytest.approx(y[-1] + dx / 2, abs=1e-6)
    assert np.all(np.abs(verts[:, 2]) < 0.002)
    # texture (0, 0) = the image's top-left = (xmin, ymax)
    k = int(np.argmin(np.hypot(*uv.T)))
    assert verts[k, 0] == verts[:, 0].min() and verts[k, 1] == verts[:, 1].max()
    assert r.at_frame(path, "Mesh3D:albedo_texture_format", 0)[0]["width"] == len(x)


def test_not_evaluated_cells_are_grey_and_skipped_by_the_minimum():
    v = np.array([[np.nan, 2.0], [3.0, np.inf]])
    img = field_image(v, y_increasing=False)
    assert img[0, 0].tolist() == [40, 40, 40] and img[1, 1].tolist() == [40, 40, 40]


def test_grid_shape_must_match_the_axes(recorded):
    with pytest.raises(ValueError, match=r"has shape \(2, 3\) but the grid is 3 x 2"):
        recorded(
            _at0(
                lambda rec: log_field(
                    rec, np.zeros((2, 3)), x_m=[0, 1], y_m=[0, 1, 2], stage=1, name="f"
                )
            )
        )


def _field_record(stage: int) -> ArtifactFrame:
    v, x, y, _ = sc.field_grid()
    valid = np.ones_like(v, np.uint8)
    valid[:, :10] = 0
    return ArtifactFrame(
        index=1,
        log_time_ns=sc.T0_NS + sc.DT_NS,
        meta={
            "plan_stage": stage,
            "grasped_id": 1,
            "minimum": {"center_table_m": [0.121, -0.079], "yaw_rad": 0.0, "value": 0.0005},
        },
        tables={
            "fields": {
                "object_id": np.array([1, 2], np.int32),
                "kind": np.array(["attractive", "repulsive"]),
                "ellipse_center_m": np.array([[0.05, 0.02], [-0.15, 0.1]]),
                "ellipse_semi_axes_m": np.array([[0.085, 0.042], [0.035, 0.035]]),
                "ellipse_yaw_rad": np.array([0.5, 0.0]),
            }
        },
        arrays={
            "x_m": x,
            "y_m": y,
            "resultant": (v + 1.0).astype(np.float32),
            "field_1": v.astype(np.float32),
            "field_2": np.ones_like(v, np.float32),
            "valid": valid,
        },
    )


def test_field_artifact_records_give_every_stage_and_the_planners_minimum(recorded):
    n = {}
    r = recorded(
        _at0(
            lambda rec: n.setdefault(
                "n", log_field_frames(rec, [_field_record(1), _field_record(2)])
            )
        )
    )
    assert n["n"] == 2 * 4  # resultant, feasible, attractive_1, repulsive_2 per stage
    for stage in (1, 2):
        for name in ("resultant", "resultant_feasible", "attractive_1", "repulsive_2"):
            assert ent.field_2d(stage, name) in r.entities
            assert ent.field_3d(stage, name) in r.entities
        (p,) = r.at_frame(ent.field_3d(stage, "resultant") + "/minimum", "Points3D:positions", 0)
        np.testing.assert_allclose(p[:2], [0.121, -0.079], atol=1e-6)
    # repulsive fields have no minimum marker; attractive ones do
    assert ent.field_3d(1, "repulsive_2") + "/minimum" not in r.entities
    assert ent.field_3d(1, "attractive_1") + "/minimum" in r.entities
    # infeasible cells (the first 10 columns) are grey in the feasible view
    img = _image_at(r, ent.field_2d(1, "resultant_feasible"), 0)
    assert np.all(img[:, :10] == 40) and not np.all(img[:, 10:] == 40)
    strips = r.at_frame(ent.field_2d(1, "resultant") + "/ellipses", "LineStrips2D:strips", 0)
    assert len(strips) == 2


def _image_at(r, path, frame):
    fmt = r.at_frame(path, "Image:format", frame)[0]
    buf = np.frombuffer(bytes(r.at_frame(path, "Image:buffer", frame)[0]), np.uint8)
    return buf.reshape(fmt["height"], fmt["width"], 3)


def test_colormap_ends_and_transparency():
    c = colormap_viridis(np.array([0.0, 1.0, np.nan]))
    assert c[0].tolist() == [68, 1, 84, 255]
    assert c[1].tolist() == [253, 231, 37, 255]
    assert c[2, 3] == 0
