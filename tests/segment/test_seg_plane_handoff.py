"""The table plane fitted once per scene (``table_stage.fit_frame_plane``) and handed on: the
segmentation with it is the segmentation without it, and the detector's table crop reads it
instead of fitting its own."""

from __future__ import annotations

import numpy as np

from ecgrasp.detect.roi import table_roi
from ecgrasp.segment.segmenter import segment_frame
from ecgrasp.segment.table_stage import fit_frame_plane
from ecgrasp.simulate import random_layout, render_frame


def _frame(seed):
    scene = random_layout(6, rng=seed, gap_range_m=(0.01, 0.03))
    return render_frame(scene, rng=seed)


def test_a_handed_plane_gives_the_same_segmentation():
    for seed in (3, 11):
        fr = _frame(seed)
        kw = {"T_base_from_camera": fr.T_base_from_camera, "rgb": fr.color_rgb, "rng": seed}
        own = segment_frame(fr.depth_m, fr.intrinsics, **kw)
        fit = fit_frame_plane(
            fr.depth_m, fr.intrinsics, T_base_from_camera=fr.T_base_from_camera, rng=seed
        )
        handed = segment_frame(fr.depth_m, fr.intrinsics, plane_fit=fit, **kw)
        assert np.array_equal(own.plane_camera, fit.plane)
        assert np.array_equal(own.labels, handed.labels) and len(own.ids) >= 4
        assert own.plane_rms_m == handed.plane_rms_m


def test_the_table_crop_reads_a_handed_plane():
    fr = _frame(3)
    fit = fit_frame_plane(fr.depth_m, fr.intrinsics, rng=0)
    roi = table_roi(fr.depth_m, fr.intrinsics, plane_camera=fit.plane)
    assert roi.status == "ok" and np.array_equal(roi.plane_camera, fit.plane)
    own = table_roi(fr.depth_m, fr.intrinsics, rng=0)
    # the same table, so (nearly) the same crop
    assert np.abs(np.subtract(roi.box_xyxy_px, own.box_xyxy_px)).max() <= 4
    # a plane that is not the table's (tilted 90 degrees) finds no table there
    wrong = table_roi(fr.depth_m, fr.intrinsics, plane_camera=np.array([1.0, 0.0, 0.0, 5.0]))
    assert wrong.status == "failed"


def test_too_little_depth_is_a_failed_fit():
    fr = _frame(3)
    empty = np.full_like(fr.depth_m, np.nan)
    fit = fit_frame_plane(empty, fr.intrinsics, rng=0)
    assert fit.status == "failed" and "depth reading" in fit.reason
