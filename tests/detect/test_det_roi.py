"""Table region from depth, tiles and their merge."""

from __future__ import annotations

import numpy as np
import pytest
from detect_logs import TABLE_BOX, intrinsics, table_depth_m

from ecgrasp.detect.postprocess import box_iou
from ecgrasp.detect.roi import merge_detections, table_roi, tile_boxes, touches_inner_edge


def test_table_roi_is_the_table_box_plus_margin():
    intr = intrinsics(600, 400)
    roi = table_roi(table_depth_m(600, 400, intr), intr, margin_frac=0.05, rng=0)
    assert roi.status == "ok"
    x0, y0, x1, y1 = roi.box_xyxy_px
    tx0, ty0, tx1, ty1 = TABLE_BOX
    mx, my = 0.05 * (tx1 - tx0), 0.05 * (ty1 - ty0)
    assert abs(x0 - (tx0 - mx)) <= 4 and abs(x1 - (tx1 + mx)) <= 4
    assert abs(y0 - (ty0 - my)) <= 4 and y1 == 400  # clipped to the image
    # the fitted plane is the simulated one: normal (0, -cos 50, -sin 50), d = 0.8
    a = np.radians(50)
    np.testing.assert_allclose(roi.plane_camera[:3], [0, -np.cos(a), -np.sin(a)], atol=0.01)
    assert abs(roi.plane_camera[3] - 0.8) < 0.01


def test_objects_standing_on_the_table_widen_the_box():
    intr = intrinsics(600, 400)
    depth = table_depth_m(600, 400, intr)
    # a 20 cm tall object at the far (top) edge of the table: pixels above the table box
    plain = table_roi(depth, intr, rng=0).box_xyxy_px
    box = depth.copy()
    box[120:160, 280:320] = depth[160, 300] - 0.15  # closer to the camera than the table
    widened = table_roi(box, intr, rng=0).box_xyxy_px
    assert widened[1] < plain[1]


def test_no_depth_fails_with_a_reason():
    intr = intrinsics(64, 48)
    roi = table_roi(np.full((48, 64), np.nan, np.float32), intr)
    assert roi.status == "failed" and "no table plane" in roi.reason and roi.box_xyxy_px is None


def test_tiles_cover_the_image_with_overlap():
    tiles = tile_boxes(640, 480, grid=(2, 2), overlap_frac=0.25)
    assert len(tiles) == 4
    assert tiles[0][:2] == (0, 0) and tiles[-1][2:] == (640, 480)
    w = tiles[0][2] - tiles[0][0]
    overlap = tiles[0][2] - tiles[1][0]
    assert abs(overlap / w - 0.25) < 0.01


def test_inner_edge_boxes_are_flagged_image_edges_are_not():
    tile = (0, 0, 400, 300)  # top-left tile of a 640x480 image
    boxes = np.array([[0, 0, 50, 50], [350, 10, 399, 60], [10, 250, 60, 299], [100, 100, 200, 200]])
    assert touches_inner_edge(boxes, tile, width=640, height=480).tolist() == [
        False, True, True, False,
    ]  # fmt: skip


def test_merge_keeps_best_of_overlapping_same_class_and_drops_unkept():
    a = (np.array([[0, 0, 10, 10.0]]), np.array(["cup"]), np.array([0.6]), np.array([True]))
    b = (
        np.array([[1, 0, 11, 10.0], [50, 50, 60, 60]]),
        np.array(["cup", "cup"]),
        np.array([0.9, 0.8]),
        np.array([True, False]),
    )
    kept = merge_detections([a, b])
    assert kept.tolist() == [[1, 0]]


@pytest.mark.realdata
def test_tiles_find_the_small_cups_of_a_real_frame(torch_detector):
    """uois image_0000: the squashed full frame misses the small cups that tiles find."""
    from detect_logs import load_reference_image

    from ecgrasp.detect.roi import detect_with_roi

    img = load_reference_image("uois/image_0000.npy")
    full, _ = detect_with_roi(torch_detector, img, mode="full", score_threshold=0.4)
    tiles, info = detect_with_roi(torch_detector, img, mode="tiles", score_threshold=0.4)
    assert len(info["crops_xyxy_px"]) == 5 and info["crops_xyxy_px"][0] == [0, 0, 640, 480]
    assert int(np.sum(full.labels == "cup")) == 0
    assert int(np.sum(tiles.labels == "cup")) >= 2  # measured 3 (0.89, 0.62, 0.58)
    # what the full frame finds, tiles find too (same class, IoU >= 0.5)
    for b, lb in zip(full.boxes_xyxy_px, full.labels, strict=True):
        same = tiles.boxes_xyxy_px[tiles.labels == lb]
        assert len(same) and box_iou(b, same).max() >= 0.5, lb


@pytest.mark.realdata("reference/detector")
def test_roi_table_without_a_table_falls_back_to_the_full_frame(tmp_path):
    from detect_logs import load_reference_image, write_log
    from typer.testing import CliRunner

    from ecgrasp.io.artifact import read_artifact
    from ecgrasp_cli.app import app

    log = write_log(tmp_path / "flat.mcap", [load_reference_image("coffee.png")], with_table=False)
    out = tmp_path / "det.npz"
    r = CliRunner().invoke(app, ["detect", str(log), "-o", str(out)])
    assert r.exit_code == 0, r.output
    fr = read_artifact(out).frames[0]
    assert fr.meta["roi"] == "full" and fr.meta["reason"].startswith("no table plane")
    assert "cup" in set(fr.tables["detections"]["label"])
