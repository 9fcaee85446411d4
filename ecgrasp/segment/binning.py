"""A large frame segmented at the size the segmentation is tuned for, and its objects back at
the frame's own size.

The segmentation's pixel-counted thresholds (``min_cluster_points``, the dark pass's region
and margin in pixels, the flat pass's window in cells, ...) were set on 640x480 frames
(RealSense and Kinect v2 frames, 0.2-0.3 Mpx). A 1280x720 or 1920x1080 frame (a RealSense's
or an Azure Kinect's colour-registered depth) puts 3-7 times as many pixels on each object:
resampled to twice its size, the same `uois` frame gave another object count in 5 of 9
frames. Such a frame is binned by the largest whole factor whose bins still number
``MIN_SHARE`` x the tuned size (the mean of each block's readings on its nearer surface,
the mean colour, the intrinsics of the coarser grid: what a lower-resolution camera at the
same place would read), segmented there, and each object is given back the frame's pixels
with a reading in its blocks.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from ecgrasp.camera import CameraIntrinsics
from ecgrasp.segment.organized import back_project_planar, transform_planar

#: the bins number at least this share of ``work_pixels``: a Kinect v2's 512x424 (0.71 of
#: 640x480) is a size the thresholds were set at too, 320x240 (0.25) is not (the resampled
#: `uois` frames gave another object count in 6 of 9 frames there)
MIN_SHARE = 0.7


def bin_factor(shape: tuple[int, int], work_pixels: int) -> int:
    """The largest whole factor ``b`` (>= 1) whose b x b bins of an image of ``shape`` (H, W)
    still number ``MIN_SHARE`` x ``work_pixels`` or more: ``floor(sqrt(H W / (MIN_SHARE
    work_pixels)))``. With 640x480: 1280x720 and 1280x960 are halved, 1920x1080 divided by
    3; 640x480, 848x480, 960x540 and 960x720 stay. 1 when ``work_pixels`` is 0."""
    if work_pixels <= 0:
        return 1
    h, w = shape
    b = int(np.floor(np.sqrt(h * w / (MIN_SHARE * work_pixels))))
    return max(1, min(b, h, w))


#: a block's readings farther than this behind its nearest one lie on another surface: a
#: block across a depth edge reads its nearer surface, not a depth between the two (which
#: would bridge objects a centimetre apart, as a time-of-flight camera's mixed pixels do)
EDGE_M = 0.01


def bin_depth(depth_m: np.ndarray, b: int) -> np.ndarray:
    """(H // b, W // b) float32: the mean of each b x b block's readings of ``depth_m`` ((H, W)
    metres; NaN, 0 or a non-finite value = no reading) within :data:`EDGE_M` of its nearest
    one, NaN where the block has none. The last rows and columns that fill no block are left
    out."""
    import cv2

    h, w = depth_m.shape[0] // b, depth_m.shape[1] // b
    z = np.array(depth_m[: h * b, : w * b], dtype=np.float32)  # (a contiguous copy)
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(z) & (z > 0)
    z[~ok] = np.inf
    nearest = z.reshape(h, b, w, b).min(axis=(1, 3))
    ok &= z <= np.repeat(np.repeat(nearest, b, axis=0), b, axis=1) + np.float32(EDGE_M)
    z[~ok] = 0.0
    # INTER_AREA at a whole factor: each block's mean (the readings' share of it, for the
    # mask), 10x faster than numpy's sum over the reshaped blocks' axes
    mean = cv2.resize(z, (w, h), interpolation=cv2.INTER_AREA)
    share = cv2.resize(ok.view(np.uint8).astype(np.float32), (w, h), interpolation=cv2.INTER_AREA)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(share > 0, mean / share, np.float32(np.nan)).astype(np.float32)


def bin_colour(rgb: np.ndarray, b: int) -> np.ndarray:
    """(H // b, W // b, 3) uint8: the mean colour of each b x b block of ``rgb``."""
    import cv2

    h, w = rgb.shape[0] // b, rgb.shape[1] // b
    crop = np.ascontiguousarray(rgb[: h * b, : w * b])
    return cv2.resize(crop, (w, h), interpolation=cv2.INTER_AREA)


def bin_intrinsics(K: CameraIntrinsics, b: int) -> CameraIntrinsics:
    """The intrinsics of the b x b blocks' grid: block (i, j) covers pixels b i .. b i + b - 1,
    so its centre, pixel ``b i + (b - 1) / 2``, is block coordinate i: ``c' = (c - (b - 1) / 2)
    / b``, ``f' = f / b``."""
    half = 0.5 * (b - 1)
    return CameraIntrinsics(
        width=K.width // b,
        height=K.height // b,
        fx=K.fx / b,
        fy=K.fy / b,
        cx=(K.cx - half) / b,
        cy=(K.cy - half) / b,
        distortion_model=K.distortion_model,
        distortion=K.distortion,
    )


def unbin_labels(labels: np.ndarray, b: int, shape: tuple[int, int], valid: np.ndarray):
    """(H, W) int32: each block's label (``labels``, (H // b, W // b) int) on its pixels that
    have a reading (``valid``, (H, W) bool); 0 on the rows and columns that filled no block."""
    import cv2

    h, w = shape
    out = np.zeros((h, w), dtype=np.int32)
    lab = np.ascontiguousarray(labels, dtype=np.int32)
    # (nearest at a whole factor: pixel (y, x) takes block (y // b, x // b))
    up = cv2.resize(lab, (lab.shape[1] * b, lab.shape[0] * b), interpolation=cv2.INTER_NEAREST)
    out[: up.shape[0], : up.shape[1]] = up
    out[~valid] = 0
    return out


def segment_on_bins(depth_m, intrinsics, rgb, b: int, segment):
    """``segment(depth, intrinsics, rgb)`` (a :class:`~ecgrasp.segment.segmenter.Geometry`)
    run on the frame's b x b bins, its objects and rejected clusters given back the frame's
    own pixels with a reading in their bins, and the frame's own cloud and readings kept with
    them (``points_table_m``, ``valid``); the binning's time in ``timings`` (``bin``)."""
    t0 = time.perf_counter()
    rgb_b = None if rgb is None else bin_colour(np.asarray(rgb), b)
    small = bin_depth(depth_m, b), bin_intrinsics(intrinsics, b)
    t_bin = time.perf_counter() - t0
    g = segment(*small, rgb_b)
    t0 = time.perf_counter()
    shape = np.shape(depth_m)
    if g.failed is not None:  # (its counts are the bins')
        reason = f"{g.failed.reason} (counted on its {b}x{b} bins)"
        g.failed = replace(g.failed, labels=np.zeros(shape, np.int32), reason=reason)
    else:
        pts_cam = back_project_planar(depth_m, intrinsics)
        g.valid = np.isfinite(pts_cam[..., 2])
        g.points_table_m = transform_planar(g.table.T_tc, pts_cam)
        g.labels = unbin_labels(g.labels, b, shape, g.valid)
        if g.rejected is not None:
            labels = unbin_labels(g.rejected.labels, b, shape, g.valid)
            g.rejected = replace(g.rejected, labels=labels)
    bin_ms = 1e3 * (t_bin + time.perf_counter() - t0)
    total = g.timings.pop("total")  # (the last key stays the last)
    g.timings["bin"] = bin_ms
    g.timings["total"] = total + bin_ms
    return g
